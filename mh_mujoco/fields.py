"""Typed dataclass fields: one check of a frozen dataclass's plain fields against their
annotations, shared by the task specs and the learner profiles, so that a value from any door
(a task file, `--set`, a recipe, a stored config.json) is refused the same way."""

from __future__ import annotations

import math
from dataclasses import fields

PLAIN = frozenset(("int", "float", "bool", "str", "None"))


def check_field_types(instance, error: type[Exception]) -> None:
    """Each plain field of `instance` (annotated with int, float, bool, str, or a union of them
    with None) holds its type: int (not bool); float (an int is taken and stored as float;
    finite); bool; str. Raises `error` naming the field otherwise. Other fields (nested specs,
    tuples) are left to their own checks."""
    for item in fields(instance):
        kinds = {part.strip() for part in str(item.type).split("|")}
        if not kinds <= PLAIN:
            continue
        value = getattr(instance, item.name)
        if value is None and "None" in kinds:
            continue
        if "bool" in kinds:
            ok = isinstance(value, bool)
        elif "int" in kinds:
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif "float" in kinds:
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if ok and not math.isfinite(value):
                raise error(f"{item.name} must be a finite number, got {value!r}")
            if ok and isinstance(value, int):
                object.__setattr__(instance, item.name, float(value))
        else:
            ok = isinstance(value, str)
        if not ok:
            raise error(f"{item.name} must be of type {item.type}, got {value!r}")
