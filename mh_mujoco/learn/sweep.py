"""A sweep's cells: the logic `tools/reproduce.py` and its Ray runner (`learn.sweep_ray`) share.

A cell is one training run of the protocol: a job `(task, variant, seed)`, where the variant is
an algorithm, optionally with `train --set` changes (`maddpg:twin_critics=False,reward.credit=
shared`). It trains with `mh-mujoco train` into its own run dir under the protocol's `out`
(resuming from a checkpoint when one is there), then evaluates the deterministic policy with
`mh-mujoco eval` on the fixed evaluation episodes (`EVAL_SEED` on). Each command runs as a
subprocess that dies with its parent, so a killed sweep leaves no trainer behind.

`summarise` gathers the run dirs into the results file (docs/FORMATS.md): one entry per (task,
variant) over its seeds, the scripted references on the same episodes, and what trained each
run dir (its `commands.jsonl`, under protocol.trained_by); a file whose cells were not all
trained straight by the sweep's own command (trained by earlier commands, or resumed) says
`"collected": true` in its protocol and lists those cells (protocol.collected_cells).

Plain functions over a frozen `Protocol`: no argument parsing, no Ray (the CLI and the Ray
runner import this module, never the other way round).
"""

from __future__ import annotations

import csv
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mh_mujoco.errors import UserError
from mh_mujoco.evaluate import EVAL_SEED
from mh_mujoco.files import atomic_write_text
from mh_mujoco.learn.commands import ALGORITHM_NAMES

PAPER_TASKS = ("spread_low", "spread_mid", "spread_high")
REFERENCE_POLICIES = ("heuristic", "random")
COMMANDS_FILE = "commands.jsonl"  # written by `mh-mujoco train` (trainer.record_command)

Job = tuple[str, str, int]
"""A cell: (task, variant, seed); the variant is ALGO or ALGO:FIELD=VALUE,..."""


@dataclass(frozen=True, kw_only=True)
class Protocol:
    """One sweep: its cells, their budget and where their run dirs go."""

    out: Path
    """Folder of the run dirs (`<task>/<variant>/s<seed>`), logs/ and references/; absolute,
    since the commands run in `cwd` (and Ray workers anywhere)."""
    tasks: tuple[str, ...] = PAPER_TASKS
    """Tasks of the main table."""
    algos: tuple[str, ...] = ALGORITHM_NAMES
    """Algorithms of the main table."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds of the main table."""
    ablations: tuple[tuple[str, str], ...] = ()
    """Extra cells (task, variant), reported under 'ablations'."""
    ablation_seeds: tuple[int, ...] = (0, 1)
    """Training seeds of the ablations."""
    episodes: int = 15_000
    """Training episodes per cell (`train --episodes`)."""
    eval_episodes: int = 200
    """Evaluation episodes per cell, from EVAL_SEED on."""
    num_envs: int = 64
    """B, parallel envs while training."""
    profile: str = "paper"
    """The learner's hyper-parameter profile."""
    update_every: int | None = None
    """`train --update-every` (None: the profile's)."""
    checkpoint_every: int | None = None
    """`train --checkpoint-every` (None: train's default)."""
    eval_every: int | None = None
    """`train --eval-every`: evaluations during training on the validation seeds, whose
    time-to-success figures each cell's entry then gives (`learn.evals`; None: none)."""
    cpus_per_cell: int = 1
    """Threads a cell's trainer, OpenMP and BLAS may use (`train --threads`)."""
    cwd: Path | None = None
    """Working directory of the `mh-mujoco` commands (None: this process's)."""
    batch_seeds: bool = False
    """Train the seeds of each (task, variant) in one `train --seeds` process (`seed_batches`);
    their run dirs are the cells' own. False: one process per cell."""

    def main_jobs(self) -> list[Job]:
        return [(t, a, s) for t in self.tasks for a in self.algos for s in self.seeds]

    def ablation_jobs(self) -> list[Job]:
        return [(t, v, s) for t, v in self.ablations for s in self.ablation_seeds]

    def jobs(self) -> list[Job]:
        """Every cell once, the longest first (fewer idle cores at the end)."""
        return sorted(
            set(self.main_jobs() + self.ablation_jobs()), key=lambda j: (-cell_cost(j), j)
        )


def variant_parts(variant: str) -> tuple[str, list[str]]:
    """'maddpg:twin_critics=False,reward.credit=shared' -> ('maddpg', ['twin_critics=False',
    'reward.credit=shared']); a plain algorithm has no changes. A piece without '=' continues
    the value before it (a field of several names: 'task.training_arenas=low,mid')."""
    algo, _, changes = variant.partition(":")
    pairs: list[str] = []
    for piece in changes.split(","):
        if pairs and "=" not in piece:
            pairs[-1] += f",{piece}"
        elif piece:
            pairs.append(piece)
    return algo, pairs


def parse_ablation(item: str, profile: str, known_tasks: list[str]) -> tuple[str, str]:
    """'TASK:ALGO[:FIELD=VALUE,...]' -> (task, variant); UserError when the task, the algorithm
    or a change is one `train` would refuse."""
    task, _, variant = item.partition(":")
    if task not in known_tasks:
        raise UserError(f"unknown ablation task {task!r}; known tasks: {', '.join(known_tasks)}")
    algo, sets = variant_parts(variant)
    if algo not in ALGORITHM_NAMES:
        raise UserError(
            f"unknown ablation algorithm in {item!r}; use TASK:ALGO[:FIELD=VALUE,...], ALGO one "
            f"of {', '.join(ALGORITHM_NAMES)}"
        )
    if any("=" not in pair for pair in sets) or (":" in variant and not sets):
        raise UserError(
            f"bad ablation {item!r}: the changes after ALGO: are FIELD=VALUE pairs, comma-separated"
        )
    check_changes(item, task, profile, sets)
    return task, variant


def check_changes(item: str, task: str, profile: str, sets: list[str]) -> None:
    """UserError for an ablation's `train --set` changes that train would refuse."""
    from mh_mujoco.learn.overrides import apply_overrides, parse_overrides
    from mh_mujoco.learn.profiles import PROFILES
    from mh_mujoco.task import load_task

    if not sets or profile not in PROFILES:
        return
    try:
        apply_overrides(PROFILES[profile], load_task(task), parse_overrides(sets))
    except UserError as exc:
        raise UserError(f"bad ablation {item!r}: {exc}") from None


COST = {"mhddpg": 3.0, "maddpg": 1.1, "ddpg": 1.0}
"""Relative run time of a cell, to start the longest first."""


def cell_cost(job: Job) -> float:
    return COST[variant_parts(job[1])[0]] * (1.5 if "diffdrive" in job[0] else 1.0)


def cell_dir(out: Path, job: Job) -> Path:
    task, variant, seed = job
    return Path(out) / task / variant.replace(":", "+") / f"s{seed}"


def cell_name(out: Path, job: Job) -> str:
    """The cell's run dir relative to `out`: 'spread_low/ddpg/s0'."""
    return cell_dir(out, job).relative_to(out).as_posix()


def cell_done(protocol: Protocol, run_dir: Path) -> bool:
    """Whether the cell's eval.json is there, of this protocol's training and eval episodes."""
    eval_path = run_dir / "eval.json"
    if not eval_path.is_file():
        return False
    done = json.loads(eval_path.read_text())
    return (
        done.get("trained_episodes") == protocol.episodes
        and done.get("episodes") == protocol.eval_episodes
    )


def cell_state(protocol: Protocol, run_dir: Path) -> str:
    """'done' (its eval.json is this protocol's), 'resume' (a checkpoint to continue from),
    'restart' (a run dir killed before its first checkpoint: deleted, then trained anew) or
    'new'. Reads only."""
    from mh_mujoco.learn.rundir import latest_checkpoint

    if cell_done(protocol, run_dir):
        return "done"
    if not (run_dir / "config.json").is_file():
        return "new"
    return "resume" if latest_checkpoint(run_dir / "checkpoints") is not None else "restart"


def resume_flags(run_dir: Path) -> list[str]:
    """`--resume` for a run dir with a checkpoint. A run dir killed before its first checkpoint
    holds nothing to resume (train refuses it): it is deleted, under the trainers' lock, so the
    cell starts over."""
    from mh_mujoco.learn.run_checks import exclusive
    from mh_mujoco.learn.rundir import latest_checkpoint

    if not (run_dir / "config.json").is_file():
        return []
    if latest_checkpoint(run_dir / "checkpoints") is not None:
        return ["--resume"]
    with exclusive(run_dir):  # UserError while a trainer still runs there
        shutil.rmtree(run_dir)
    return []


def train_argv(
    protocol: Protocol, job: Job, *, resume: bool, seeds: list[int] | None = None
) -> list[str]:
    """The `mh-mujoco train` arguments of a cell (with `seeds`: of those seeds of the cell's
    task and variant, trained together into their cells' run dirs)."""
    task, variant, seed = job
    algo, sets = variant_parts(variant)
    which = ["--seed", str(seed)] if seeds is None else ["--seeds", ",".join(map(str, seeds))]
    out = cell_dir(protocol.out, job)
    return [
        "train",
        task,
        "--algo",
        algo,
        *which,
        "--episodes",
        str(protocol.episodes),
        "--num-envs",
        str(protocol.num_envs),
        "--profile",
        protocol.profile,
        "--out",
        str(out if seeds is None else out.parent),
        "--no-progress",
        *[flag for pair in sets for flag in ("--set", pair)],
        *(["--update-every", str(protocol.update_every)] if protocol.update_every else []),
        *(
            ["--checkpoint-every", str(protocol.checkpoint_every)]
            if protocol.checkpoint_every
            else []
        ),
        *(["--eval-every", str(protocol.eval_every)] if protocol.eval_every else []),
        "--threads",
        str(protocol.cpus_per_cell),
        *(["--resume"] if resume else []),
    ]


def eval_argv(protocol: Protocol, run_dir: Path) -> list[str]:
    """The `mh-mujoco eval` arguments of a cell's run dir."""
    episodes = str(protocol.eval_episodes)
    return ["eval", str(run_dir), "--episodes", episodes, "--seed", str(EVAL_SEED), "--json"]


def reference_argv(protocol: Protocol, task: str, policy: str) -> list[str]:
    """`mh-mujoco eval TASK --policy POLICY` on the protocol's evaluation episodes."""
    episodes, seed = str(protocol.eval_episodes), str(EVAL_SEED)
    return ["eval", task, "--policy", policy, "--episodes", episodes, "--seed", seed, "--json"]


def reference_path(protocol: Protocol, task: str, policy: str) -> Path:
    return protocol.out / "references" / f"{task}_{policy}_{protocol.eval_episodes}.json"


DIE_WITH_PARENT = """import ctypes, os, signal, sys
ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: die with the parent
if os.getppid() != int(sys.argv[1]):  # the parent died before prctl
    sys.exit(1)
os.execv(sys.executable, [sys.executable, "-m", "mh_mujoco.cli", *sys.argv[2:]])
"""
"""Launches `mh-mujoco` so that a killed sweep (its driver, a Ray worker) never leaves a trainer
running on: an orphan would hold its run dir's lock and the rerun could not resume it."""


def mh(args: list[str], *, log: Path, threads: int = 1, cwd: Path | None = None) -> str:
    """Run one `mh-mujoco` command, its output appended to `log`; returns its stdout; raises
    RuntimeError on failure. `threads` caps OpenMP and BLAS threads (torch uses 1)."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    env.update(
        {
            name: str(threads)
            for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
        }
    )
    command = [sys.executable, "-m", "mh_mujoco.cli", *args]
    if sys.platform.startswith("linux"):
        command = [sys.executable, "-c", DIE_WITH_PARENT, str(os.getpid()), *args]
    log.parent.mkdir(parents=True, exist_ok=True)  # a sweep whose cells were all done has no logs/
    with log.open("a") as out:
        out.write(f"$ mh-mujoco {shlex.join(args)}\n")
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd)
    with log.open("a") as out:
        out.write(result.stdout + result.stderr)
    if result.returncode != 0:
        raise RuntimeError(
            f"`mh-mujoco {shlex.join(args)}` failed (exit {result.returncode}); see {log}"
        )
    return result.stdout


def cell_log(protocol: Protocol, job: Job) -> Path:
    task, _, seed = job
    return protocol.out / "logs" / f"{task}_{cell_dir(protocol.out, job).parent.name}_s{seed}.log"


def run_cell(protocol: Protocol, job: Job) -> float | None:
    """Train (or resume) and evaluate one cell into `cell_dir`; returns the seconds it took, None
    when it was done already. Raises RuntimeError when a command fails (or is killed)."""
    run_dir = cell_dir(protocol.out, job)
    if cell_done(protocol, run_dir):
        return None
    log = cell_log(protocol, job)
    start = time.time()
    resume = resume_flags(run_dir) == ["--resume"]
    threads, cwd = protocol.cpus_per_cell, protocol.cwd
    mh(train_argv(protocol, job, resume=resume), log=log, threads=threads, cwd=cwd)
    mh(eval_argv(protocol, run_dir), log=log, threads=threads, cwd=cwd)
    return time.time() - start


def seed_batches(protocol: Protocol, jobs: list[Job]) -> list[list[Job]]:
    """The units a sweep runs: with `batch_seeds`, the cells of each (task, variant) together
    (in `jobs`' order), else one cell each."""
    if not protocol.batch_seeds:
        return [[job] for job in jobs]
    units: dict[tuple[str, str], list[Job]] = {}
    for job in jobs:
        units.setdefault(job[:2], []).append(job)
    return list(units.values())


def batch_plan(protocol: Protocol, unit: list[Job]) -> tuple[list[Job], bool] | None:
    """How a unit of `seed_batches` trains together: (its cells to train, resume), or None when
    they cannot (one cell, or cells in different states: each then runs alone). Reads only."""
    states = {job: cell_state(protocol, cell_dir(protocol.out, job)) for job in unit}
    todo = [job for job in unit if states[job] != "done"]
    kinds = {states[job] for job in todo}
    if len(todo) < 2 or kinds not in ({"new"}, {"resume"}):
        return None
    return todo, kinds == {"resume"}


def run_batch(protocol: Protocol, unit: list[Job]) -> list[tuple[Job, float]]:
    """Train (or resume) and evaluate a unit of `seed_batches`: its cells in one `train --seeds`
    process when `batch_plan` allows, else each alone (`run_cell`); returns (cell, seconds) of
    each cell trained (a batch's cells report the batch's seconds)."""
    plan = batch_plan(protocol, unit)
    if plan is None:
        done = [(job, run_cell(protocol, job)) for job in unit]
        return [(job, seconds) for job, seconds in done if seconds is not None]
    todo, resume = plan
    log = cell_log(protocol, todo[0]).with_name(cell_log(protocol, todo[0]).stem + "_seeds.log")
    threads, cwd = protocol.cpus_per_cell, protocol.cwd
    start = time.time()
    seeds = [job[2] for job in todo]
    mh(train_argv(protocol, todo[0], resume=resume, seeds=seeds), log=log, threads=threads, cwd=cwd)
    for job in todo:
        mh(eval_argv(protocol, cell_dir(protocol.out, job)), log=log, threads=threads, cwd=cwd)
    seconds = time.time() - start
    return [(job, seconds) for job in todo]


def report_cell(job: Job, seconds: float) -> None:
    task, variant, seed = job
    print(f"{task:12s} {variant:7s} seed {seed}: {seconds:6.0f} s", flush=True)


def run_cells_here(
    protocol: Protocol, jobs: list[Job], *, workers: int, report: Callable[[Job, float], None]
) -> None:
    """Run `jobs` on this machine, `workers` side by side; `report(job, seconds)` as each
    trained cell finishes. Raises RuntimeError when a cell's command fails."""
    from concurrent.futures import ThreadPoolExecutor

    def one(unit: list[Job]) -> None:
        for job, seconds in run_batch(protocol, unit):
            report(job, seconds)

    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(one, seed_batches(protocol, jobs)))


def scripted_reference(protocol: Protocol, task: str, policy: str) -> dict:
    """`eval TASK --policy POLICY` on the protocol's evaluation episodes (cached in out)."""
    path = reference_path(protocol, task, policy)
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        argv = reference_argv(protocol, task, policy)
        output = mh(argv, log=path.with_suffix(".log"), cwd=protocol.cwd)
        atomic_write_text(path, output)
    return json.loads(path.read_text())


def learning_success(run_dir: Path, fraction: float = 0.1) -> float:
    """Mean success of the last `fraction` of training episodes (the paper's Fig. 8 reads
    success during learning)."""
    with (run_dir / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    tail = rows[-max(1, int(len(rows) * fraction)) :]
    return float(np.mean([float(row["success"]) for row in tail]))


def cell_summary(protocol: Protocol, run_dirs: list[Path]) -> dict:
    """The results file's entry of one (task, variant) over its seeds' run dirs."""
    evals = [json.loads((d / "eval.json").read_text()) for d in run_dirs]
    walls = []
    for d in run_dirs:
        with (d / "metrics.csv").open() as f:
            rows = list(csv.DictReader(f))
        walls.append(float(rows[-1]["wall_s"]))
    success = np.array([e["success_rate"] for e in evals])

    def mean(key: str) -> float:
        return float(np.mean([e[key] for e in evals]))

    return {
        "success_mean": float(success.mean()),
        "success_std": float(success.std()),
        "seeds": len(evals),
        "episodes": protocol.episodes,
        "success_per_seed": success.tolist(),
        **{f"{key}_mean": mean(key) for key in evals[0] if key.startswith("success_rate_at_")},
        "worst_goal_distance_median_m_mean": mean("worst_goal_distance_median_m"),
        "learning_success_last10pct_mean": float(np.mean([learning_success(d) for d in run_dirs])),
        "coverage_mean": mean("coverage"),
        "coverage_per_seed": [e["coverage"] for e in evals],
        "return_mean": mean("return_mean"),
        "return_per_seed": [e["return_mean"] for e in evals],
        "collisions_mean": mean("collisions_mean"),
        "obstacle_hits_mean": mean("obstacle_hits_mean"),
        "train_wall_s_mean": float(np.mean(walls)),
        **time_to_success_entry(run_dirs),
    }


def time_to_success_entry(run_dirs: list[Path]) -> dict:
    """`time_to_success_per_seed` where a cell's run dirs have evaluations during training: per
    seed, the training episodes and wall seconds at which it first reached 50, 80 and 90 %
    evaluated success (`learn.evals.time_to_success`; None where never, or for a seed without
    evaluations); {} when none has."""
    from mh_mujoco.learn.evals import run_time_to_success

    per_seed = [run_time_to_success(d) for d in run_dirs]
    return {"time_to_success_per_seed": per_seed} if any(per_seed) else {}


def training_commands(run_dir: Path) -> list[dict] | None:
    """The run dir's `commands.jsonl` entries (command, from_episodes, episodes, started), one
    per start or resume; None when it has none (trained before run dirs recorded them)."""
    path = run_dir / COMMANDS_FILE
    if not path.is_file():
        return None
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def trained_straight(commands: list[dict] | None) -> bool:
    """Whether one command took the run from 0 episodes to its total (entries that trained
    nothing, a resume at the total, do not count)."""
    if commands is None:
        return False
    trained = [c for c in commands if c["from_episodes"] < c["episodes"]]
    return len(trained) == 1 and trained[0]["from_episodes"] == 0


def summarise(protocol: Protocol, *, command: str, trained_now: set[Job]) -> dict:
    """The results file of the protocol's finished cells. `command` is the sweep's own command
    line (stored as protocol.command); `trained_now` the cells this command trained. Every cell's
    training commands go to protocol.trained_by; when a cell was not trained straight by this
    command (trained earlier, or resumed) protocol says `"collected": true` and lists those
    cells in protocol.collected_cells."""
    out = protocol.out
    trained_by = {
        cell_name(out, job): training_commands(cell_dir(out, job)) for job in protocol.jobs()
    }
    collected = sorted(
        cell_name(out, job)
        for job in protocol.jobs()
        if job not in trained_now or not trained_straight(trained_by[cell_name(out, job)])
    )
    results: dict = {
        "protocol": {
            "episodes": protocol.episodes,
            "eval_episodes": protocol.eval_episodes,
            "eval_seed": EVAL_SEED,
            "seeds": list(protocol.seeds),
            "num_envs": protocol.num_envs,
            "profile": protocol.profile,
            "update_every": protocol.update_every,
            **({"eval_every": protocol.eval_every} if protocol.eval_every else {}),
            "ablation_seeds": list(protocol.ablation_seeds),
            "command": command,
            **({"collected": True, "collected_cells": collected} if collected else {}),
            "trained_by": dict(sorted(trained_by.items())),
        }
    }
    cells = grouped(out, protocol.main_jobs())
    ablations = grouped(out, protocol.ablation_jobs())
    for (task, variant), run_dirs in cells.items():
        results.setdefault(task, {})[variant] = cell_summary(protocol, run_dirs)
    for task in dict.fromkeys([t for t, _ in cells] + [t for t, _ in ablations]):
        for policy in REFERENCE_POLICIES:
            ref = scripted_reference(protocol, task, policy)
            results.setdefault("references", {}).setdefault(task, {})[policy] = {
                key: ref[key] for key in ref if key not in ("task", "policy", "seed", "return_std")
            }
    for (task, variant), run_dirs in ablations.items():
        results.setdefault("ablations", {}).setdefault(task, {})[variant] = cell_summary(
            protocol, run_dirs
        )
    return results


def grouped(out: Path, jobs: list[Job]) -> dict[tuple[str, str], list[Path]]:
    """{(task, variant): [run dir of each seed]}, in the order of `jobs`."""
    groups: dict[tuple[str, str], list[Path]] = {}
    for job in jobs:
        groups.setdefault(job[:2], []).append(cell_dir(out, job))
    return groups


def plot_argvs(protocol: Protocol, plots: Path) -> list[list[str]]:
    """The `mh-mujoco plot` arguments of each task's curves (main cells and ablations pooled)."""
    groups: dict[str, list[str]] = {}
    for (task, _), run_dirs in grouped(
        protocol.out, protocol.main_jobs() + protocol.ablation_jobs()
    ).items():
        groups.setdefault(task, []).extend(str(d) for d in run_dirs)
    return [
        ["plot", *dict.fromkeys(dirs), "--out", str(plots / f"curves_{task}.png")]
        for task, dirs in groups.items()
    ]
