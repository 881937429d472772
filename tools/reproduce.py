"""Run the paper's experiment: tasks x algorithms x seeds, the same real-step budget for all.

    python tools/reproduce.py                         # the full protocol (see --help)
    python tools/reproduce.py --episodes 3000 --seeds 0 --tasks spread_low   # a quick look
    python tools/reproduce.py --ray                   # the cells as tasks on local Ray
    python tools/reproduce.py --ray --address HEAD:6379 --out /shared/runs   # on a cluster

Every cell trains with `mh-mujoco train` (same episodes of T = 40 real steps for every
algorithm), then evaluates the deterministic policy with `mh-mujoco eval` on the same
`--eval-episodes` fixed-seed episodes. `--jobs` runs cells side by side (2 uses both cores);
`--ray` runs them as Ray tasks instead (`tools/sweep_ray.py`), the same cells and results. An
interrupted protocol resumes: a cell with its eval.json is kept, a cell with a checkpoint is
resumed (`--resume`), the rest start over. Results go to `docs/results/paper.json`, learning curves to
`docs/figures/curves_<task>.png`.

An ablation cell is `--ablation TASK:ALGO` or `--ablation TASK:ALGO:FIELD=VALUE,FIELD=VALUE`:
the protocol's profile with `mh-mujoco train --set` changes (a Profile field, or `reward.FIELD`
of the task's reward), reported under its variant name `ALGO:FIELD=VALUE,...`.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mh_mujoco.files import atomic_write_text  # noqa: E402
from mh_mujoco.learn.commands import PROFILE_NAMES  # noqa: E402
from mh_mujoco.task import task_names  # noqa: E402

ALGORITHMS = ("ddpg", "maddpg", "mhddpg")
PAPER_TASKS = ("spread_low", "spread_mid", "spread_high")
EVAL_SEED = 100_000  # evaluation episodes never share seeds with training rounds


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(PAPER_TASKS), help="comma-separated task names")
    parser.add_argument("--algos", default=",".join(ALGORITHMS), help="comma-separated algorithms")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated training seeds")
    parser.add_argument("--episodes", type=int, default=15_000, help="training episodes per cell")
    parser.add_argument(
        "--eval-episodes", type=int, default=200, help="evaluation episodes per cell"
    )
    parser.add_argument("--num-envs", type=int, default=64, help="B, parallel envs while training")
    parser.add_argument("--profile", default="paper", help="learner hyper-parameter profile")
    parser.add_argument(
        "--update-every",
        type=int,
        default=None,
        help="override the profile's level-0 transitions per update round (train --update-every)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="cells run side by side on this machine (default 2; with --ray: local Ray's slots)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        default=None,
        metavar="EPISODES",
        help="train --checkpoint-every: what a killed cell can lose (default: train's)",
    )
    parser.add_argument(
        "--ray", action="store_true", help="run the cells as Ray tasks (needs mh_mujoco[ray])"
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --ray: a running cluster's HOST:PORT, ray://HOST:PORT or auto (default: "
        "start Ray on this machine); --out must then be on storage every node sees",
    )
    parser.add_argument(
        "--cpus-per-cell",
        type=int,
        default=1,
        help="CPUs a cell reserves on Ray and threads its OpenMP/BLAS and MuJoCo batch may use "
        "(train --threads; default 1)",
    )
    parser.add_argument(
        "--retries",
        type=int,
        default=2,
        help="with --ray: times a cell that died is rerun (it resumes from its checkpoint)",
    )
    parser.add_argument(
        "--ablation",
        action="append",
        default=[],
        metavar="TASK:ALGO[:FIELD=VALUE,...]",
        help="an extra cell (repeatable), reported under 'ablations' (e.g. spread_mid_anchor:mhddpg, "
        "or spread_low_matched:maddpg:twin_critics=False for the profile with train --set changes)",
    )
    parser.add_argument(
        "--ablation-seeds", default="0,1", help="comma-separated training seeds of the ablations"
    )
    parser.add_argument("--out", default="runs/reproduce", help="where the run dirs go")
    parser.add_argument("--results", default="docs/results/paper.json", help="the results file")
    parser.add_argument("--plots", default="docs/figures", help="folder for curves_<task>.png")
    args = parser.parse_args(argv)
    args.tasks = [t for t in args.tasks.split(",") if t]
    args.algos = [a for a in args.algos.split(",") if a]
    known = task_names()
    for task in args.tasks:
        if task not in known:
            fail(f"unknown task {task!r}; known tasks: {', '.join(known)}")
    for algo in args.algos:
        if algo not in ALGORITHMS:
            fail(f"unknown algorithm {algo!r}; valid: {', '.join(ALGORITHMS)}")
    ablations = []
    for item in args.ablation:
        task, _, variant = item.partition(":")
        if task not in known:
            fail(f"unknown ablation task {task!r}; known tasks: {', '.join(known)}")
        algo, sets = variant_parts(variant)
        if algo not in ALGORITHMS:
            fail(
                f"unknown ablation algorithm in {item!r}; use TASK:ALGO[:FIELD=VALUE,...], ALGO one of {', '.join(ALGORITHMS)}"
            )
        if any("=" not in pair for pair in sets) or (":" in variant and not sets):
            fail(
                f"bad ablation {item!r}: the changes after ALGO: are FIELD=VALUE pairs, comma-separated"
            )
        check_changes(item, task, args.profile, sets)
        ablations.append((task, variant))
    args.ablation = ablations
    if args.profile not in PROFILE_NAMES:
        fail(f"unknown profile {args.profile!r}; valid: {', '.join(PROFILE_NAMES)}")
    for flag in ("seeds", "ablation_seeds"):
        text = getattr(args, flag)
        try:
            setattr(args, flag, [int(s) for s in text.split(",") if s])
        except ValueError:
            fail(f"--{flag.replace('_', '-')} must be comma-separated integers, got {text!r}")
    for flag in (
        "episodes",
        "eval_episodes",
        "num_envs",
        "jobs",
        "checkpoint_every",
        "cpus_per_cell",
        "update_every",
    ):
        if getattr(args, flag) is not None and getattr(args, flag) < 1:
            fail(
                f"--{flag.replace('_', '-')} must be a positive integer, got {getattr(args, flag)}"
            )
    if not args.seeds:
        fail("--seeds must name at least one seed")
    if args.retries < 0:
        fail(f"--retries must be a non-negative integer, got {args.retries}")
    if args.address is not None and not args.ray:
        fail(
            "--address names a Ray cluster and needs --ray (python tools/reproduce.py --ray --address HOST:PORT)"
        )
    if args.address is not None and args.jobs is not None:
        fail(
            "--jobs sets the cells side by side on this machine; on a cluster (--address) each node runs as many cells as its CPUs / --cpus-per-cell"
        )
    args.jobs = args.jobs or 2
    args.out = str(Path(args.out).resolve())  # train runs with cwd=ROOT, Ray workers anywhere
    return args


DIE_WITH_PARENT = """import ctypes, os, signal, sys
ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: die with the parent
if os.getppid() != int(sys.argv[1]):  # the parent died before prctl
    sys.exit(1)
os.execv(sys.executable, [sys.executable, "-m", "mh_mujoco.cli", *sys.argv[2:]])
"""
"""Launches `mh-mujoco` so that a killed sweep (its driver, a Ray worker) never leaves a trainer
running on: an orphan would hold its run dir's lock and the rerun could not resume it."""


def mh(*args: str, log: Path, threads: int = 1) -> str:
    """Run one `mh-mujoco` command, its output appended to `log`; returns its stdout; raises on
    failure. `threads` caps OpenMP and BLAS threads (torch uses 1, `TrainConfig.num_threads`)."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    env.update(
        {
            name: str(threads)
            for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
        }
    )
    command = [sys.executable, "-m", "mh_mujoco.cli", *args]
    log.parent.mkdir(parents=True, exist_ok=True)  # a sweep whose cells were all done has no logs/ yet
    if sys.platform.startswith("linux"):
        command = [sys.executable, "-c", DIE_WITH_PARENT, str(os.getpid()), *args]
    with log.open("a") as out:
        out.write(f"$ mh-mujoco {' '.join(args)}\n")
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=ROOT)
    with log.open("a") as out:
        out.write(result.stdout + result.stderr)
    if result.returncode != 0:
        raise RuntimeError(
            f"`mh-mujoco {' '.join(args)}` failed (exit {result.returncode}); see {log}"
        )
    return result.stdout


def check_changes(item: str, task: str, profile: str, sets: list[str]) -> None:
    """Refuse (exit 2) an ablation's `train --set` changes that train would refuse."""
    from mh_mujoco.errors import UserError
    from mh_mujoco.learn.overrides import apply_overrides, parse_overrides
    from mh_mujoco.learn.profiles import PROFILES
    from mh_mujoco.task import load_task

    if not sets or profile not in PROFILES:
        return
    try:
        apply_overrides(PROFILES[profile], load_task(task), parse_overrides(sets))
    except UserError as exc:
        fail(f"bad ablation {item!r}: {exc}")


def variant_parts(variant: str) -> tuple[str, list[str]]:
    """'maddpg:twin_critics=False,reward.credit=shared' -> ('maddpg', ['twin_critics=False',
    'reward.credit=shared']); a plain algorithm has no changes."""
    algo, _, changes = variant.partition(":")
    return algo, [pair for pair in changes.split(",") if pair]


def cell_dir(args: argparse.Namespace, task: str, algo: str, seed: int) -> Path:
    return Path(args.out) / task / algo.replace(":", "+") / f"s{seed}"


def cell_done(args: argparse.Namespace, run_dir: Path) -> bool:
    """Whether the cell's eval.json is there, of this protocol's training and eval episodes."""
    eval_path = run_dir / "eval.json"
    if not eval_path.is_file():
        return False
    done = json.loads(eval_path.read_text())
    return (
        done.get("trained_episodes") == args.episodes and done.get("episodes") == args.eval_episodes
    )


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


def run_cell(args: argparse.Namespace, task: str, algo: str, seed: int) -> float | None:
    """Train (or resume) and evaluate one cell into `cell_dir`; returns the seconds it took, None
    when it was done already. Raises RuntimeError when a command fails (or is killed)."""
    run_dir = cell_dir(args, task, algo, seed)
    if cell_done(args, run_dir):
        return None
    log = Path(args.out) / "logs" / f"{task}_{run_dir.parent.name}_s{seed}.log"
    algo, sets = variant_parts(algo)
    log.parent.mkdir(parents=True, exist_ok=True)
    start = time.time()
    resume = resume_flags(run_dir)
    mh(
        "train",
        task,
        "--algo",
        algo,
        "--seed",
        str(seed),
        "--episodes",
        str(args.episodes),
        "--num-envs",
        str(args.num_envs),
        "--profile",
        args.profile,
        "--out",
        str(run_dir),
        "--no-progress",
        *[flag for pair in sets for flag in ("--set", pair)],
        *(["--update-every", str(args.update_every)] if args.update_every else []),
        *(["--checkpoint-every", str(args.checkpoint_every)] if args.checkpoint_every else []),
        "--threads",
        str(args.cpus_per_cell),
        *resume,
        log=log,
        threads=args.cpus_per_cell,
    )
    mh(
        "eval",
        str(run_dir),
        "--episodes",
        str(args.eval_episodes),
        "--seed",
        str(EVAL_SEED),
        "--json",
        log=log,
        threads=args.cpus_per_cell,
    )
    return time.time() - start


def report_cell(job: tuple[str, str, int], seconds: float) -> None:
    task, algo, seed = job
    print(f"{task:12s} {algo:7s} seed {seed}: {seconds:6.0f} s", flush=True)


def run_and_report(args: argparse.Namespace, job: tuple[str, str, int]) -> None:
    seconds = run_cell(args, *job)
    if seconds is not None:
        report_cell(job, seconds)


def scripted_reference(args: argparse.Namespace, task: str, policy: str) -> dict:
    """`eval TASK --policy POLICY` on the protocol's evaluation episodes (cached in --out)."""
    path = Path(args.out) / "references" / f"{task}_{policy}_{args.eval_episodes}.json"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        argv = ["eval", task, "--policy", policy, "--episodes", str(args.eval_episodes)]
        output = mh(*argv, "--seed", str(EVAL_SEED), "--json", log=path.with_suffix(".log"))
        atomic_write_text(path, output)
    return json.loads(path.read_text())


def learning_success(run_dir: Path, fraction: float = 0.1) -> float:
    """Mean success of the last `fraction` of training episodes (the paper's Fig. 8 reads
    success during learning)."""
    with (run_dir / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    tail = rows[-max(1, int(len(rows) * fraction)) :]
    return float(np.mean([float(row["success"]) for row in tail]))


def cell_summary(args: argparse.Namespace, run_dirs: list[Path]) -> dict:
    """The results.json entry of one (task, algo) cell over its seeds."""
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
        "episodes": args.episodes,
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
    }


def summarise(args: argparse.Namespace, cells: dict, ablations: dict) -> dict:
    results: dict = {
        "protocol": {
            "episodes": args.episodes,
            "eval_episodes": args.eval_episodes,
            "eval_seed": EVAL_SEED,
            "seeds": args.seeds,
            "num_envs": args.num_envs,
            "profile": args.profile,
            "update_every": args.update_every,
            "ablation_seeds": args.ablation_seeds,
            "command": "python tools/reproduce.py " + " ".join(sys.argv[1:]),
        }
    }
    for (task, algo), run_dirs in cells.items():
        results.setdefault(task, {})[algo] = cell_summary(args, run_dirs)
    for task in dict.fromkeys([t for t, _ in cells] + [t for t, _ in ablations]):
        for policy in ("heuristic", "random"):
            ref = scripted_reference(args, task, policy)
            results.setdefault("references", {}).setdefault(task, {})[policy] = {
                key: ref[key] for key in ref if key not in ("task", "policy", "seed", "return_std")
            }
    for (task, algo), run_dirs in ablations.items():
        results.setdefault("ablations", {}).setdefault(task, {})[algo] = cell_summary(
            args, run_dirs
        )
    return results


COST = {"mhddpg": 3.0, "maddpg": 1.1, "ddpg": 1.0}
"""Relative run time of a cell, to start the longest first (fewer idle cores at the end)."""


def cell_cost(job: tuple[str, str, int]) -> float:
    return COST[variant_parts(job[1])[0]] * (1.5 if "diffdrive" in job[0] else 1.0)


def run_on_ray(args: argparse.Namespace, jobs: list[tuple[str, str, int]]) -> int:
    """The cells as Ray tasks; 0, or 1 when a cell failed for good (listed on stderr)."""
    try:
        import ray  # noqa: F401 (only to tell a missing extra from a broken sweep module)
    except ImportError:
        fail("--ray needs Ray: pip install 'mh_mujoco[ray]' (or drop --ray to run the cells here)")
    sys.path.insert(0, str(ROOT / "tools"))
    from sweep_ray import SweepError, run_cells

    try:
        failed = run_cells(args, jobs, cost=cell_cost, report=report_cell)
    except SweepError as exc:
        fail(str(exc))
    for (task, algo, seed), why in failed:
        print(f"error: cell {task} {algo} seed {seed} failed: {why}", file=sys.stderr)
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    main_jobs = [(t, a, s) for t in args.tasks for a in args.algos for s in args.seeds]
    extra_jobs = [(t, a, s) for t, a in args.ablation for s in args.ablation_seeds]
    jobs = sorted(set(main_jobs + extra_jobs), key=lambda j: (-cell_cost(j), j))
    todo = [job for job in jobs if not cell_done(args, cell_dir(args, *job))]  # never redone
    if args.ray and todo:
        if run_on_ray(args, todo):
            return 1
    elif todo:
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            list(pool.map(lambda job: run_and_report(args, job), todo))
    cells: dict = {}
    for job in main_jobs:
        cells.setdefault(job[:2], []).append(cell_dir(args, *job))
    ablations: dict = {}
    for job in extra_jobs:
        ablations.setdefault(job[:2], []).append(cell_dir(args, *job))
    results = summarise(args, cells, ablations)
    Path(args.results).parent.mkdir(parents=True, exist_ok=True)
    Path(args.results).write_text(json.dumps(results, indent=2) + "\n")
    groups: dict = {}
    for (task, _algo), run_dirs in list(cells.items()) + list(ablations.items()):
        groups.setdefault(task, []).extend(str(d) for d in run_dirs)
    for task, dirs in groups.items():
        mh(
            "plot",
            *dict.fromkeys(dirs),
            "--out",
            str(Path(args.plots) / f"curves_{task}.png"),
            log=Path(args.out) / "logs" / "plot.log",
        )
    print(f"wrote {args.results}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
