"""`train --set FIELD=VALUE`: one-run changes of the profile's fields and the task's reward
fields, for ablations ("the strong profile without twin critics") without a new profile or
task file. `config.json` keeps them (key "overrides") beside the resolved profile and task.

A key names a `Profile` field (`twin_critics=False`), with the prefix `reward.` a
`RewardSpec` field (`reward.credit=shared`), or with the prefix `task.` a plain (number, text,
flag) `TaskSpec` field (`task.goal_order=nearest`) or, by a dotted path, a plain field of one of
its parts: `task.sensing.see_robots=True` (the `RangeSensing`), `task.levels.1.horizon=4` (level
1's `LevelSpec`; levels are numbered from 0, the real level). A value is parsed as None,
True/False, an integer, a float, else text, and must have the type of the field it replaces;
a field of several names takes them comma-separated (`task.training_arenas=low,mid,high`).
Path changes are applied one by one after the plain ones, in the order given, and the task's
own checks run on the result (so `task.levels.0.horizon=10 --set task.levels.1.horizon=4`
changes the hierarchy's horizons; note that it also changes the episode length, their product).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.learn.profiles import Profile
from mh_mujoco.task import TaskSpec

FLAG_FIELDS = ("update_every", "learning_starts", "buffer_capacity", "batch_size")
"""Profile fields that `mh-mujoco train` also takes as flags (--update-every ...): the same
changes as `--set FIELD=VALUE`, applied and checked the same way (`with_flag_changes`)."""
REWARD_PREFIX = "reward."
TASK_PREFIX = "task."


def with_flag_changes(config, overrides: dict) -> dict:
    """`overrides` with the FLAG_FIELDS that `config` (a TrainConfig) sets, as --set pairs."""
    flags = {name: getattr(config, name) for name in FLAG_FIELDS}
    return {name: value for name, value in flags.items() if value is not None} | dict(overrides)


def parse_value(text: str):
    """'None' / 'True' / 'False' / an int / a float, else the text itself."""
    if text == "None":
        return None
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


ARENA_KEYS = ("task.arena", "task.training_arenas")
"""Fields naming arenas: an .xml among them is kept as its absolute path."""


def parse_overrides(pairs: list[str]) -> dict:
    """['key=value', ...] -> {key: parsed value}; UserError for a pair without '='. An arena
    file in `task.arena` or `task.training_arenas` becomes its absolute path (as `train
    --arena` makes it), so that the run's config.json finds it from anywhere: eval, --resume."""
    out: dict = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise UserError(f"--set takes FIELD=VALUE, got {pair!r}")
        if key in ARENA_KEYS and ".xml" in value:
            names = [part.strip() for part in value.split(",")]
            value = ",".join(str(Path(n).resolve()) if n.endswith(".xml") else n for n in names)
        out[key] = parse_value(value)
    return out


def _fields(cls) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)}


def _checked(owner, name: str, value, what: str):
    """`value` as the type of `owner.name`; UserError naming the field when it does not fit."""
    fields = _fields(type(owner))
    if name not in fields or name == "name":
        valid = ", ".join(n for n in fields if n != "name")
        raise UserError(f"--set: {what} has no field {name!r}; valid: {valid}")
    current = getattr(owner, name)
    optional = "None" in str(fields[name].type)
    if value is None:
        if optional:
            return None
    elif isinstance(current, bool) or "bool" in str(fields[name].type):
        if isinstance(value, bool):
            return value
        raise UserError(f"--set {name}: expected True or False, got {value!r}")
    elif isinstance(current, float) or str(fields[name].type).startswith("float"):
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif isinstance(current, int) or str(fields[name].type).startswith("int"):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif isinstance(current, str):
        if isinstance(value, str):
            return value
    elif str(fields[name].type).startswith("tuple[str"):  # comma-separated: a,b,c
        if isinstance(value, str):
            return tuple(part.strip() for part in value.split(",") if part.strip())
    else:
        raise UserError(f"--set cannot change {what} field {name!r} (of type {fields[name].type})")
    raise UserError(f"--set {name}: expected a value of type {fields[name].type}, got {value!r}")


def _replaced_at(owner, path: list[str], value, what: str):
    """`owner` (a dataclass) with the plain field at the dotted `path` set to `value`: each
    step but the last names a field holding a dataclass, or a tuple of them followed by an
    index. UserError naming the path when a step does not exist."""
    name, rest = path[0], path[1:]
    if not rest:
        checked = _checked(owner, name, value, what)
        try:  # the dataclass's own checks
            return dataclasses.replace(owner, **{name: checked})
        except ValueError as exc:
            raise UserError(f"--set: {exc}") from None
    fields = _fields(type(owner))
    if name not in fields:
        valid = ", ".join(n for n in fields if n != "name")
        raise UserError(f"--set: {what} has no field {name!r}; valid: {valid}")
    part = getattr(owner, name)
    if part is None:
        raise UserError(f"--set: {what} field {name!r} is None here; nothing to change in it")
    if isinstance(part, tuple):
        index = rest[0]
        if not (index.isdigit() and int(index) < len(part)) or len(rest) < 2:
            raise UserError(
                f"--set: {what} field {name!r} needs an index 0..{len(part) - 1} and a field "
                f"after it (e.g. {name}.0.FIELD), got {'.'.join(rest)!r}"
            )
        i = int(index)
        items = list(part)
        items[i] = _replaced_at(items[i], rest[1:], value, f"{type(items[i]).__name__} {name}.{i}")
        changed = tuple(items)
    elif dataclasses.is_dataclass(part):
        changed = _replaced_at(part, rest, value, type(part).__name__)
    else:
        raise UserError(f"--set: {what} field {name!r} has no fields of its own")
    try:  # the owner's own checks on the changed part (a TaskSpec checks its levels)
        return dataclasses.replace(owner, **{name: changed})
    except ValueError as exc:
        raise UserError(f"--set: {exc}") from None


def apply_overrides(profile: Profile, task: TaskSpec, overrides: dict) -> tuple[Profile, TaskSpec]:
    """The profile and task with `overrides` applied; UserError for an unknown field, a value
    of the wrong type or a combination the dataclasses refuse."""
    profile_changes, reward_changes, task_changes, path_changes = {}, {}, {}, []
    for key, value in overrides.items():
        if key.startswith(REWARD_PREFIX):
            name = key[len(REWARD_PREFIX) :]
            reward_changes[name] = _checked(task.reward, name, value, "the task's RewardSpec")
        elif key.startswith(TASK_PREFIX) and "." in key[len(TASK_PREFIX) :]:
            path_changes.append((key[len(TASK_PREFIX) :].split("."), value))
        elif key.startswith(TASK_PREFIX):
            name = key[len(TASK_PREFIX) :]
            task_changes[name] = _checked(task, name, value, "TaskSpec")
        else:
            profile_changes[key] = _checked(profile, key, value, "Profile")
    try:
        profile = dataclasses.replace(profile, **profile_changes)
        reward = dataclasses.replace(task.reward, **reward_changes)
        task = dataclasses.replace(task, reward=reward, **task_changes)
    except ValueError as exc:  # the dataclasses' own checks (TaskError is a ValueError too)
        raise UserError(f"--set: {exc}") from None
    for path, value in path_changes:
        task = _replaced_at(task, path, value, "TaskSpec")
    return profile, task


def _stored_at(stored, path: list[str]):
    """The value at a dotted path of a stored config dict (lists indexed by number), or None."""
    for step in path:
        if isinstance(stored, list) and step.isdigit() and int(step) < len(stored):
            stored = stored[int(step)]
        elif isinstance(stored, dict):
            stored = stored.get(step)
        else:
            return None
    return stored


def stored_mismatch(stored: dict, overrides: dict) -> str | None:
    """For `--resume`: the first override that differs from the run's config.json, as
    'FIELD=stored value', or None when all agree."""
    for key, value in overrides.items():
        if key.startswith(REWARD_PREFIX):
            have = stored["task"].get("reward", {}).get(key[len(REWARD_PREFIX) :])
        elif key.startswith(TASK_PREFIX):
            have = _stored_at(stored["task"], key[len(TASK_PREFIX) :].split("."))
        else:
            have = stored["profile"].get(key)
        if isinstance(have, list) and isinstance(value, str):  # a tuple field, comma-separated
            have = ",".join(str(part) for part in have)
        if have != value and not (isinstance(have, float) and have == value):
            return f"{key}={have}"
    return None
