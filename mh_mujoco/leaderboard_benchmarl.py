"""BenchMARL's cells of the leaderboard (`benchmarl/<algo>`): train, score, make the cell.

One cell is one (task, algorithm, seed) run in its own folder `<out>/benchmarl/<algo>/<task>/
s<seed>` (`s<seed>-<digest>` with `--benchmarl-set` changes), in two processes, as a learner's
cell is (`mh_mujoco.learn.sweep`):
- training: `python -m mh_mujoco.benchmarl algorithm=<algo> task=mh_mujoco/<task> seed=<seed>
  experiment.max_n_frames=<frames> ...`, BenchMARL's published configuration (its shipped YAMLs:
  experiment base_experiment, the algorithm's, model layers/mlp) with the task's shipped YAML,
  plus what only saves or places the run (`TRAIN_SETTINGS`) and any `--benchmarl-set` changes;
- scoring: `python -m mh_mujoco.benchmarl.score <folder> --task <task> --episodes <N>`, the
  deterministic policy of the checkpoint on the suite's episodes by the project's evaluation,
  its JSON kept as the folder's `eval.json` beside `train.json` (the training command).

A folder whose eval.json has this cell's training command and evaluation episodes is done; one
whose training finished (its checkpoint, train.json of this command) is only scored; anything
else in it is removed and trained again from the start (BenchMARL resumes from a checkpoint only
with the replay buffer in it, which `TRAIN_SETTINGS` leaves out of the end checkpoint).

This module does not import BenchMARL: the commands run in subprocesses that die with this one.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mh_mujoco.errors import UserError
from mh_mujoco.leaderboard import TUNED_SUFFIX

TRAIN_SETTINGS = (
    "experiment.checkpoint_at_end=True",
    "experiment.exclude_buffer_from_checkpoint=True",
)
"""Added to BenchMARL's configuration: save the trained policy at the end, without the replay
buffer (hundreds of MB at the suite's budget; the policy is what is scored)."""
OWN_KEYS = ("algorithm", "task", "seed", "experiment.max_n_frames", "experiment.save_folder")
"""Overrides the cell sets itself (with TRAIN_SETTINGS, task.nthread and hydra's run dir)."""
LAUNCH = """import ctypes, os, runpy, signal, sys
ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: die with the parent
if os.getppid() != int(sys.argv[1]):  # the parent died before prctl
    sys.exit(1)
module, sys.argv = sys.argv[2], [sys.argv[2], *sys.argv[3:]]
runpy.run_module(module, run_name="__main__", alter_sys=True)
"""
"""Runs `python -m MODULE ARGS` so that a killed leaderboard leaves no trainer running on."""


@dataclass(frozen=True, kw_only=True)
class BenchmarlCell:
    """One BenchMARL run of the leaderboard."""

    out: Path
    """The leaderboard's run folder (`run --out`), absolute."""
    task: str
    algorithm: str
    """BenchMARL's name (mappo, iddpg, ...)."""
    seed: int
    frames: int
    """`experiment.max_n_frames` (BenchMARL rounds it up to whole collection batches)."""
    eval_episodes: int
    changes: tuple[str, ...] = ()
    """`--benchmarl-set` hydra overrides (KEY=VALUE): changes to the published configuration."""
    threads: int = 1
    """OpenMP/BLAS threads and MuJoCo's batch threads (`task.nthread`)."""
    tuned: bool = False
    """`changes` are the algorithm's documented tuned configuration (`BENCHMARL_TUNED`)."""

    @property
    def row(self) -> str:
        """The leaderboard row: `benchmarl/<algo>`, or `benchmarl/<algo>-tuned`."""
        return f"benchmarl/{self.algorithm}{TUNED_SUFFIX if self.tuned else ''}"

    @property
    def run_name(self) -> str:
        """`s<seed>`, and for a run with changes `s<seed>-<digest of the changes>`: a changed
        run never takes (or clears) the folder of the published configuration's run."""
        if not self.changes:
            return f"s{self.seed}"
        digest = hashlib.sha256("\n".join(self.changes).encode()).hexdigest()[:8]
        return f"s{self.seed}-{digest}"

    @property
    def folder(self) -> Path:
        return self.out / "benchmarl" / self.algorithm / self.task / self.run_name

    @property
    def log(self) -> Path:
        return self.out / "logs" / f"benchmarl_{self.algorithm}_{self.task}_{self.run_name}.log"

    def train_args(self) -> list[str]:
        """The `python -m mh_mujoco.benchmarl` hydra overrides of the run."""
        return [
            f"algorithm={self.algorithm}",
            f"task=mh_mujoco/{self.task}",
            f"seed={self.seed}",
            f"experiment.max_n_frames={self.frames}",
            f"experiment.save_folder={self.folder}",
            *TRAIN_SETTINGS,
            f"task.nthread={self.threads}",
            f"hydra.run.dir={self.folder / 'hydra'}",
            *self.changes,
        ]

    def score_args(self) -> list[str]:
        return [str(self.folder), "--task", self.task, "--episodes", str(self.eval_episodes)]

    def train_command(self) -> str:
        return shlex.join(["python", "-m", "mh_mujoco.benchmarl", *self.train_args()])

    def score_command(self) -> str:
        return shlex.join(["python", "-m", "mh_mujoco.benchmarl.score", *self.score_args()])

    def state(self) -> str:
        """ "done" (scored, by this command and episodes), "trained" (to score) or "new"."""
        done = read_json(self.folder / "eval.json")
        if done.get("train_command") == self.train_command() and (
            done.get("episodes") == self.eval_episodes
        ):
            return "done"
        trained = read_json(self.folder / "train.json").get("command") == self.train_command()
        if trained and any(self.folder.glob("*/checkpoints/checkpoint_*.pt")):
            return "trained"
        return "new"


def check_changes(changes: list[str]) -> tuple[str, ...]:
    """`--benchmarl-set` items as hydra overrides; UserError for one that is no KEY=VALUE or
    sets what the cell sets itself."""
    own = (*OWN_KEYS, *(item.partition("=")[0] for item in TRAIN_SETTINGS), "task.nthread")
    for item in changes:
        key, equals, _ = item.partition("=")
        key = key.lstrip("+~")
        if not equals or not key:
            raise UserError(
                f"--benchmarl-set {item!r}: give KEY=VALUE, a BenchMARL hydra override such as "
                "experiment.lr=0.0003"
            )
        if key in own or key.startswith("hydra."):
            raise UserError(
                f"--benchmarl-set {item!r}: the leaderboard sets {key} itself; valid: other "
                "experiment.*, algorithm.*, model.* and task options"
            )
    return tuple(changes)


def read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def run_module(module: str, args: list[str], *, log: Path, threads: int, cwd: Path) -> str:
    """`python -m module args`, its output appended to `log`; returns its stdout; RuntimeError
    naming the log when it fails."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[name] = str(threads)
    command = [sys.executable, "-m", module, *args]
    if sys.platform.startswith("linux"):
        command = [sys.executable, "-c", LAUNCH, str(os.getpid()), module, *args]
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as out:
        out.write(f"$ python -m {module} {shlex.join(args)}\n")
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd)
    with log.open("a") as out:
        out.write(result.stdout + result.stderr)
    if result.returncode != 0:
        lines = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
        said = f": {lines[-1].removeprefix('error: ')}" if lines else ""
        raise RuntimeError(
            f"`python -m {module}` failed (exit {result.returncode}){said}; see {log}"
        )
    return result.stdout


def run_cell(cell: BenchmarlCell, cwd: Path) -> float | None:
    """Train (unless trained) and score one cell into its folder; the seconds it took, None when
    it was done already. RuntimeError when a command fails."""
    state = cell.state()
    if state == "done":
        return None
    start = time.time()
    if state == "new":
        if cell.folder.exists():
            shutil.rmtree(cell.folder)
        cell.folder.mkdir(parents=True)
        (cell.folder / "train.json").write_text(json.dumps({"command": cell.train_command()}))
        run_module(
            "mh_mujoco.benchmarl", cell.train_args(), log=cell.log, threads=cell.threads, cwd=cwd
        )
    output = run_module(
        "mh_mujoco.benchmarl.score", cell.score_args(), log=cell.log, threads=cell.threads, cwd=cwd
    )
    evaluation = {**json.loads(output), "train_command": cell.train_command()}
    (cell.folder / "eval.json").write_text(json.dumps(evaluation, indent=2) + "\n")
    return time.time() - start


def benchmarl_config(evals: list[dict], train_commands: list[str] | None = None) -> dict:
    """A `benchmarl/<algo>` cell's config from its runs' scored evaluations (one per seed), and
    its extra `train_wall_s_mean`; UserError when the runs are not one cell (another algorithm,
    task, budget or configuration, or a training seed twice)."""
    first = evals[0]
    check_one_cell(evals)
    seeds = [e["training_seed"] for e in evals]
    config = {
        "algorithm": first["algorithm"],
        "benchmarl_version": first["benchmarl_version"],
        "configuration": "BenchMARL's published YAMLs (experiment base_experiment, algorithm "
        f"{first['algorithm']}, model layers/mlp) and the task's shipped YAML",
        "changes_from_published": first["changes_from_published"],
        "training_seeds": seeds,
        "checkpoints": [e["checkpoint"] for e in evals],
    }
    if train_commands is not None:
        config["train_commands"] = train_commands
    return config


def check_one_cell(runs: list[dict]) -> None:
    """UserError unless the runs (`inspect_experiment` or `score_experiment` records) differ by
    their training seed alone."""
    for key in ("algorithm", "task", "frames", "changes_from_published"):
        values = [run[key] for run in runs if key in run]
        if any(value != values[0] for value in values):
            raise UserError(
                f"the experiments are not one cell: their {key} differ ({values}); a cell's runs "
                "differ by their training seed alone"
            )
    seeds = [run["training_seed"] for run in runs]
    if len(set(seeds)) != len(seeds):
        raise UserError(f"the experiments repeat a training seed ({seeds}); one run per seed")


def train_wall_s_mean(evals: list[dict]) -> float:
    return float(np.mean([e["train_wall_s"] for e in evals]))
