"""`train --set FIELD=VALUE`: one-run changes of the profile's fields and the task's reward
fields, for ablations ("the strong profile without twin critics") without a new profile or
task file. `config.json` keeps them (key "overrides") beside the resolved profile and task.

A key names a `Profile` field (`twin_critics=False`), with the prefix `reward.` a
`RewardSpec` field (`reward.credit=shared`), or with the prefix `task.` a plain (number, text,
flag) `TaskSpec` field (`task.goal_order=nearest`). A value is parsed as None, True/False, an integer,
a float, else text, and must have the type of the field it replaces.
"""

from __future__ import annotations

import dataclasses

from mh_mujoco.errors import UserError
from mh_mujoco.learn.profiles import Profile
from mh_mujoco.task import TaskSpec

REWARD_PREFIX = "reward."
TASK_PREFIX = "task."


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


def parse_overrides(pairs: list[str]) -> dict:
    """['key=value', ...] -> {key: parsed value}; UserError for a pair without '='."""
    out: dict = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise UserError(f"--set takes FIELD=VALUE, got {pair!r}")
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
    elif isinstance(current, float) or str(fields[name].type).startswith("float"):
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif isinstance(current, int) or str(fields[name].type).startswith("int"):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif isinstance(current, str):
        if isinstance(value, str):
            return value
    else:
        raise UserError(f"--set cannot change {what} field {name!r} (of type {fields[name].type})")
    raise UserError(f"--set {name}: expected a value of type {fields[name].type}, got {value!r}")


def apply_overrides(profile: Profile, task: TaskSpec, overrides: dict) -> tuple[Profile, TaskSpec]:
    """The profile and task with `overrides` applied; UserError for an unknown field, a value
    of the wrong type or a combination the dataclasses refuse."""
    profile_changes, reward_changes, task_changes = {}, {}, {}
    for key, value in overrides.items():
        if key.startswith(REWARD_PREFIX):
            name = key[len(REWARD_PREFIX) :]
            reward_changes[name] = _checked(task.reward, name, value, "the task's RewardSpec")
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
    return profile, task


def stored_mismatch(stored: dict, overrides: dict) -> str | None:
    """For `--resume`: the first override that differs from the run's config.json, as
    'FIELD=stored value', or None when all agree."""
    for key, value in overrides.items():
        if key.startswith(REWARD_PREFIX):
            have = stored["task"].get("reward", {}).get(key[len(REWARD_PREFIX) :])
        elif key.startswith(TASK_PREFIX):
            have = stored["task"].get(key[len(TASK_PREFIX) :])
        else:
            have = stored["profile"].get(key)
        if have != value and not (isinstance(have, float) and have == value):
            return f"{key}={have}"
    return None
