"""Weights-only copies of run dirs: the policies bundled in `assets/checkpoints/<name>/`.

A training checkpoint holds the replay buffers (up to 0.4 GB at 15,000 episodes), the optimiser
moments and the RNG states, so that `--resume` continues bit-identically. An exported run dir
keeps the run-dir layout that `eval`, `rollout`, `view` and `plot` read, at a few hundred kB:

    config.json                    the run's, unchanged
    metrics.csv                    the run's, unchanged (learning curves)
    eval.json                      the run's evaluation, when it has one
    evals.csv                      its evaluations during training, when it has them (plots)
    checkpoints/ckpt_<episodes>.pt {"format", "algo", "episodes", "wall_s", "exported": True,
                                    "learner": {"model": <actors, critics and their targets>}}

It cannot be resumed (the trainer says so), and `eval` of an exported dir prints its figures
without rewriting the bundled eval.json.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.files import TMP_MARK, atomic_write


def is_exported(state: dict) -> bool:
    """True for a checkpoint written by `export_policy`."""
    return bool(state.get("exported", False))


def export_policy(run_dir: Path, dest: Path) -> Path:
    """Write the weights-only copy of `run_dir`'s latest checkpoint to the new dir `dest`.

    `dest` appears whole or not at all (built beside it, then renamed).

    Raises:
        UserError: `run_dir` is not a run dir with a checkpoint, or `dest` already exists.
    """
    import torch

    from mh_mujoco.learn.policy import load_run_policy
    from mh_mujoco.learn.rundir import CHECKPOINT_FORMAT, latest_checkpoint, load_checkpoint

    run_dir, dest = Path(run_dir), Path(dest)
    if dest.exists():
        raise UserError(f"{dest} already exists; export into a new directory")
    if not dest.parent.is_dir():
        raise UserError(f"{dest}: directory {dest.parent} does not exist")
    load_run_policy(run_dir, num_envs=1, seed=0)  # UserError unless config and weights fit
    latest = latest_checkpoint(run_dir / "checkpoints")
    assert latest is not None  # load_run_policy checked
    state = load_checkpoint(latest)
    slim = {
        "format": CHECKPOINT_FORMAT,
        "algo": state["algo"],
        "episodes": int(state["episodes"]),
        "wall_s": float(state.get("wall_s", 0.0)),
        "exported": True,
        "learner": {"model": state["learner"]["model"]},
    }
    staging = Path(tempfile.mkdtemp(prefix=f".{dest.name}{TMP_MARK}", dir=dest.parent))
    try:
        (staging / "checkpoints").mkdir()
        atomic_write(staging / "checkpoints" / latest.name, lambda f: torch.save(slim, f))
        for name in ("config.json", "metrics.csv", "eval.json", "evals.csv"):
            if (run_dir / name).is_file():
                shutil.copyfile(run_dir / name, staging / name)
        os.chmod(staging, 0o755)
        os.rename(staging, dest)  # fails, leaving dest alone, if dest appeared meanwhile
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return dest


def register(subparsers) -> None:
    """Add `export-policy` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "export-policy", help="write a weights-only copy of a run dir (for bundling or sharing)"
    )
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--out", required=True, help="the new directory to write")
    p.set_defaults(func=_cmd_export)


def _cmd_export(args) -> int:
    dest = export_policy(Path(args.run_dir), Path(args.out))
    size = sum(p.stat().st_size for p in dest.rglob("*") if p.is_file())
    print(f"wrote {dest} ({size / 1e3:.0f} kB)")
    return 0
