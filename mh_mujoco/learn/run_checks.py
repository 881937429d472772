"""The checks made on a run before anything is written or run: a run's options (one check for
every door: CLI flags, --set, recipes and a stored config.json), --resume against the stored
config, and the flock that keeps a second trainer off a run dir."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from dataclasses import dataclass
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.learn.maddpg import Profile
from mh_mujoco.learn.overrides import stored_mismatch, with_flag_changes
from mh_mujoco.task import TaskSpec

ALGORITHMS = ("ddpg", "maddpg", "mhddpg")


@dataclass(frozen=True)
class StoredRun:
    """A run dir's config.json, checked: every field the run is rebuilt from."""

    config: dict
    task: TaskSpec
    profile: Profile
    algo: str
    seed: int
    num_envs: int


def check_run_options(profile: Profile, task: TaskSpec, algo: str) -> None:
    """The checks that need the profile, the task and the algorithm together (each alone is
    checked by its own dataclass); UserError naming what does not fit."""
    if algo not in ALGORITHMS:
        raise UserError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGORITHMS)}")
    if profile.hindsight_goals != "off" and task.num_goals != task.num_robots:
        raise UserError(
            f"hindsight_goals {profile.hindsight_goals!r} relabels the goals with where the "
            f"robots ended: it needs as many goals as robots, got {task.num_goals} goals "
            f"for {task.num_robots} robots"
        )
    if profile.hindsight_subgoals != "off" and (algo != "mhddpg" or len(task.levels) < 2):
        raise UserError(
            f"hindsight_subgoals {profile.hindsight_subgoals!r} relabels the subgoals of the "
            f"levels below the top: it needs --algo mhddpg on a task with 2 or more levels, got "
            f"--algo {algo} with {len(task.levels)} level(s)"
        )
    if profile.upper_transitions != "plan":
        if algo != "mhddpg" or len(task.levels) < 2:
            raise UserError(
                f"upper_transitions {profile.upper_transitions!r} changes what MH-DDPG's "
                f"abstract levels learn from: it needs --algo mhddpg on a task with 2 or more "
                f"levels, got --algo {algo} with {len(task.levels)} level(s)"
            )
        if not task.anchor:
            raise UserError(
                f"upper_transitions {profile.upper_transitions!r} stores where the level below "
                "got, which the level starts from only in anchor mode: add --set task.anchor=True"
            )


def read_stored_run(run_dir: Path, doing: str = "") -> StoredRun:
    """The run dir's config.json, checked as a new run's options are (types, ranges, the
    horizons against the stored episode length); UserError prefixed by `doing` (e.g.
    "cannot resume: ") naming the file and the field."""
    config_path = Path(run_dir) / "config.json"
    if not config_path.is_file():
        raise UserError(
            f"{doing}{run_dir} is not a run dir (no config.json); train one with `mh-mujoco train`"
        )
    try:
        stored = json.loads(config_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(
            f"{doing}{config_path} is not a valid run config (not valid JSON: {exc})"
        ) from None
    try:
        if not isinstance(stored, dict):
            raise UserError("it is not a JSON object")
        missing = [k for k in ("task", "algo", "profile", "seed", "num_envs") if k not in stored]
        if missing:
            raise UserError(f"it lacks {', '.join(missing)}")
        task = TaskSpec.from_dict(stored["task"])
        profile = Profile.from_dict(stored["profile"])
        algo, seed, num_envs = stored["algo"], stored["seed"], stored["num_envs"]
        if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
            raise UserError(f"seed must be an integer >= 0, got {seed!r}")
        if not (isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs >= 1):
            raise UserError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        steps = stored.get("episode_steps", task.episode_steps)  # absent from early run dirs
        if steps != task.episode_steps:
            horizons = " x ".join(str(level.horizon) for level in task.levels)
            raise UserError(
                f"its levels' horizons ({horizons} = {task.episode_steps} steps) do not give "
                f"its episode_steps ({steps!r}); the networks were trained on {steps!r}-step "
                "episodes"
            )
        check_run_options(profile, task, algo)
    except UserError as exc:
        raise UserError(f"{doing}{config_path} is not a valid run config: {exc}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise UserError(
            f"{doing}{config_path} is not a valid run config ({type(exc).__name__}: {exc})"
        ) from None
    return StoredRun(stored, task, profile, algo, seed, num_envs)


def default_run_dir(task: TaskSpec, algo: str, seed: int) -> Path:
    """runs/<task>_<algo>_s<seed>, where `train` goes without --out."""
    return Path("runs") / f"{task.name}_{algo}_s{seed}"


def prepare_run_dir(config, task: TaskSpec) -> tuple[Path, StoredRun | None]:
    """Check the run dir of a `trainer.TrainConfig` against --resume, before anything is
    written; returns (run_dir, stored config or None). UserError names what does not fit."""
    run_dir = (
        Path(config.out)
        if config.out is not None
        else default_run_dir(task, config.algo, config.seed)
    )
    if not config.resume:
        if run_dir.exists() and (not run_dir.is_dir() or any(run_dir.iterdir())):
            raise UserError(
                f"run dir {run_dir} already exists; pass --resume to continue it or choose another --out"
            )
        return run_dir, None
    run = read_stored_run(run_dir, "cannot resume: ")
    stored, stored_task = run.config, run.task
    trained = {"algo": run.algo, "profile": run.profile.name, "seed": run.seed}
    for key, value in (("algo", config.algo), ("profile", config.profile), ("seed", config.seed)):
        if trained[key] != value:
            raise UserError(
                f"cannot resume: {run_dir} was trained with --{key} {trained[key]}, not {value}"
            )
    if stored_task.name != task.name:
        raise UserError(
            f"cannot resume: {run_dir} was trained on task {stored_task.name!r}, not {task.name!r}"
        )
    mismatch = stored_mismatch(stored, with_flag_changes(config, config.overrides))
    if mismatch is not None:
        raise UserError(
            f"cannot resume: {run_dir} was trained with {mismatch} (its config.json); "
            "--resume takes no flag or --set that changes the run"
        )
    if config.num_envs is not None and config.num_envs != stored["num_envs"]:
        raise UserError(
            f"cannot resume: {run_dir} was trained with --num-envs {stored['num_envs']}, not {config.num_envs}"
        )
    return run_dir, run


@contextlib.contextmanager
def exclusive(run_dir: Path):
    """Hold an flock on the run dir itself (no lock file; the kernel drops it when the
    process dies, even by SIGKILL); UserError when another trainer holds it."""
    fd = os.open(run_dir, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(
                f"run dir {run_dir} is being trained by another process; wait for it to end or "
                "stop it, then --resume"
            ) from None
        yield
    finally:
        os.close(fd)
