"""The checks `train` makes on a run dir before it writes anything: --resume against the stored
config, and the flock that keeps a second trainer off a run dir."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.learn.maddpg import Profile
from mh_mujoco.learn.overrides import stored_mismatch
from mh_mujoco.task import TaskSpec


def default_run_dir(task: TaskSpec, algo: str, seed: int) -> Path:
    """runs/<task>_<algo>_s<seed>, where `train` goes without --out."""
    return Path("runs") / f"{task.name}_{algo}_s{seed}"


def prepare_run_dir(config, task: TaskSpec) -> tuple[Path, dict | None]:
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
    config_path = run_dir / "config.json"
    if not config_path.is_file():
        raise UserError(f"cannot resume: {run_dir} is not a run dir (no config.json)")
    try:
        stored = json.loads(config_path.read_text())
        trained = {
            "algo": stored["algo"],
            "profile": stored["profile"]["name"],
            "seed": stored["seed"],
        }
        stored_task = TaskSpec.from_dict(stored["task"])
        Profile(**stored["profile"])
        int(stored["num_envs"])
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"cannot resume: {config_path} is not valid JSON ({exc})") from exc
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(
            f"cannot resume: {config_path} is not a run config ({type(exc).__name__}: {exc})"
        ) from exc
    for key, value in (("algo", config.algo), ("profile", config.profile), ("seed", config.seed)):
        if trained[key] != value:
            raise UserError(
                f"cannot resume: {run_dir} was trained with --{key} {trained[key]}, not {value}"
            )
    if stored_task.name != task.name:
        raise UserError(
            f"cannot resume: {run_dir} was trained on task {stored_task.name!r}, not {task.name!r}"
        )
    for name in ("update_every", "learning_starts", "buffer_capacity", "batch_size"):
        value = getattr(config, name)
        if value is not None and value != stored["profile"].get(name):
            raise UserError(
                f"cannot resume: {run_dir} was trained with {name}={stored['profile'].get(name)}, not {value}"
            )
    mismatch = stored_mismatch(stored, config.overrides)
    if mismatch is not None:
        raise UserError(f"cannot resume: {run_dir} was trained with --set {mismatch}")
    if config.num_envs is not None and config.num_envs != stored["num_envs"]:
        raise UserError(
            f"cannot resume: {run_dir} was trained with --num-envs {stored['num_envs']}, not {config.num_envs}"
        )
    return run_dir, stored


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
