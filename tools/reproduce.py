"""Run the paper's experiment: tasks x algorithms x seeds, the same real-step budget for all.

    python tools/reproduce.py                         # the full protocol (see --help)
    python tools/reproduce.py --episodes 3000 --seeds 0 --tasks spread_low   # a quick look
    python tools/reproduce.py --dry-run               # the cells and commands, nothing run
    python tools/reproduce.py --ray                   # the cells as tasks on local Ray
    python tools/reproduce.py --ray --address HEAD:6379 --out /shared/runs   # on a cluster

Every cell trains with `mh-mujoco train` (same episodes of T = 40 real steps for every
algorithm), then evaluates the deterministic policy with `mh-mujoco eval` on the same
`--eval-episodes` fixed-seed episodes. `--jobs` runs cells side by side (2 uses both cores);
`--ray` runs them as Ray tasks instead (`mh_mujoco.learn.sweep_ray`), the same cells and
results. An interrupted protocol resumes: a cell with its eval.json is kept, a cell with a
checkpoint is resumed (`--resume`), the rest start over. Results go to
`docs/results/paper.json`, learning curves to `docs/figures/curves_<task>.png`. The results file
stores this command (`protocol.command`, shell-quoted) and the commands that trained each run
dir (`protocol.trained_by`, from each run dir's commands.jsonl); when a cell was not trained
straight by this command (trained by an earlier one, or resumed) its protocol also says
`"collected": true` and lists those cells (`protocol.collected_cells`).

`--recipe NAME` sweeps a named recipe (`mh-mujoco recipes`): its task, method, budget and
seeds as the one ablation cell they are, with its run dirs, results file and curves under
`runs/recipes/NAME/` (never over a committed results file unless `--results` says so); flags
given beside it override the recipe's (`--recipe high_nearest_path --ablation-seeds 0`), and
the results file records the recipe (`protocol.recipe`).

An ablation cell is `--ablation TASK:ALGO` or `--ablation TASK:ALGO:FIELD=VALUE,FIELD=VALUE`:
the protocol's profile with `mh-mujoco train --set` changes (a Profile field, or `reward.FIELD`
of the task's reward), reported under its variant name `ALGO:FIELD=VALUE,...`.

The cell logic is `mh_mujoco.learn.sweep`; this script is its command line.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path
from typing import NoReturn

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mh_mujoco.errors import UserError  # noqa: E402
from mh_mujoco.learn import sweep  # noqa: E402
from mh_mujoco.learn.commands import ALGORITHM_NAMES, PROFILE_NAMES  # noqa: E402
from mh_mujoco.task import task_names  # noqa: E402

ALGORITHMS = ALGORITHM_NAMES
PAPER_TASKS = sweep.PAPER_TASKS


def fail(message: str) -> NoReturn:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


class OneLineParser(argparse.ArgumentParser):
    """A bad flag is one `error: ...` line and exit status 2 (no usage block)."""

    def error(self, message: str) -> NoReturn:
        fail(f"{message} (see --help)")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(description=__doc__.splitlines()[0])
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
        "--eval-every",
        type=int,
        default=None,
        metavar="EPISODES",
        help="train --eval-every: evaluations during training on the validation seeds; the "
        "results file then gives each seed's episodes and seconds to 50/80/90 %% success",
    )
    parser.add_argument(
        "--ray", action="store_true", help="run the cells as Ray tasks (needs mh_mujoco[ray])"
    )
    parser.add_argument(
        "--batch-seeds",
        action="store_true",
        help="train the seeds of each task and variant in one `train --seeds` process (their "
        "run dirs the cells' own; cells in different states run alone); not with --ray",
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
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="print the cells and the `mh-mujoco` commands the sweep would run, run nothing",
    )
    return parser


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The checked flags; exit status 2 with one line for a bad one."""
    args = build_parser().parse_args(argv)
    args.tasks = [t for t in args.tasks.split(",") if t]
    args.algos = [a for a in args.algos.split(",") if a]
    known = task_names()
    for task in args.tasks:
        if task not in known:
            fail(f"unknown task {task!r}; known tasks: {', '.join(known)}")
    for algo in args.algos:
        if algo not in ALGORITHMS:
            fail(f"unknown algorithm {algo!r}; valid: {', '.join(ALGORITHMS)}")
    try:
        args.ablation = [sweep.parse_ablation(item, args.profile, known) for item in args.ablation]
    except UserError as exc:
        fail(str(exc))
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
        "eval_every",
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
            "--address names a Ray cluster and needs --ray (python tools/reproduce.py --ray "
            "--address HOST:PORT)"
        )
    if args.address is not None and args.jobs is not None:
        fail(
            "--jobs sets the cells side by side on this machine; on a cluster (--address) each "
            "node runs as many cells as its CPUs / --cpus-per-cell"
        )
    if args.batch_seeds and args.ray:
        fail("--batch-seeds trains on this machine; on Ray each cell is its own task (drop one)")
    args.jobs = args.jobs or 2
    args.out = str(Path(args.out).resolve())  # train runs with cwd=ROOT, Ray workers anywhere
    return args


def protocol_of(args: argparse.Namespace) -> sweep.Protocol:
    return sweep.Protocol(
        out=Path(args.out),
        tasks=tuple(args.tasks),
        algos=tuple(args.algos),
        seeds=tuple(args.seeds),
        ablations=tuple(args.ablation),
        ablation_seeds=tuple(args.ablation_seeds),
        episodes=args.episodes,
        eval_episodes=args.eval_episodes,
        num_envs=args.num_envs,
        profile=args.profile,
        update_every=args.update_every,
        checkpoint_every=args.checkpoint_every,
        eval_every=args.eval_every,
        cpus_per_cell=args.cpus_per_cell,
        cwd=ROOT,
        batch_seeds=args.batch_seeds,
    )


def stored_command(argv: list[str]) -> str:
    """The command line the results file stores: shell-quoted, so that `shlex.split` gives
    back these arguments (an empty value included)."""
    return shlex.join(["python", "tools/reproduce.py", *argv])


def dry_run(args: argparse.Namespace, protocol: sweep.Protocol) -> None:
    """Print, as a shell script, the cells (comment lines) and each `mh-mujoco` command the
    sweep would run, in its order; runs and writes nothing."""
    jobs = protocol.jobs()
    states = {job: sweep.cell_state(protocol, sweep.cell_dir(protocol.out, job)) for job in jobs}
    todo = [job for job in jobs if states[job] != "done"]
    where = f"here, {args.jobs} side by side"
    if args.ray:
        where = "on local Ray" if args.address is None else f"on the Ray cluster at {args.address}"
    print(f"# {len(jobs)} cells, {len(todo)} to run {where}; run dirs in {protocol.out}")
    notes = {
        "done": "done (its eval.json is this protocol's), kept",
        "resume": "resumed from its latest checkpoint",
        "restart": "run dir killed before its first checkpoint: deleted, then trained anew",
        "new": "trained anew",
    }
    for unit in sweep.seed_batches(protocol, jobs):
        plan = sweep.batch_plan(protocol, unit) if len(unit) > 1 else None
        for job in unit:
            task, variant, seed = job
            print(f"# {task} {variant} seed {seed}: {notes[states[job]]}")
        if plan is not None:
            todo, resume = plan
            seeds = [job[2] for job in todo]
            train = sweep.train_argv(protocol, todo[0], resume=resume, seeds=seeds)
            print(shlex.join(["mh-mujoco", *train]))
        for job in unit:
            if states[job] == "done":
                continue
            run_dir = sweep.cell_dir(protocol.out, job)
            if plan is None:
                train = sweep.train_argv(protocol, job, resume=states[job] == "resume")
                print(shlex.join(["mh-mujoco", *train]))
            print(shlex.join(["mh-mujoco", *sweep.eval_argv(protocol, run_dir)]))
    tasks = [t for t, _, _ in protocol.main_jobs() + protocol.ablation_jobs()]
    references = [
        (task, policy)
        for task in dict.fromkeys(tasks)
        for policy in sweep.REFERENCE_POLICIES
        if not sweep.reference_path(protocol, task, policy).is_file()
    ]
    if references:
        print("# the scripted references on the same evaluation episodes")
    for task, policy in references:
        print(shlex.join(["mh-mujoco", *sweep.reference_argv(protocol, task, policy)]))
    print(f"# then the results file {args.results} and the learning curves")
    for plot in sweep.plot_argvs(protocol, Path(args.plots)):
        print(shlex.join(["mh-mujoco", *plot]))


def run_on_ray(
    args: argparse.Namespace, protocol: sweep.Protocol, jobs: list[sweep.Job], report
) -> int:
    """The cells as Ray tasks; 0, or 1 when a cell failed for good (listed on stderr)."""
    try:
        import ray  # noqa: F401 (only to tell a missing extra from a broken sweep module)
    except ImportError:
        fail("--ray needs Ray: pip install 'mh_mujoco[ray]' (or drop --ray to run the cells here)")
    from mh_mujoco.learn import sweep_ray

    try:
        failed = sweep_ray.run_cells(
            protocol,
            jobs,
            address=args.address,
            local_slots=args.jobs,
            retries=args.retries,
            cost=sweep.cell_cost,
            report=report,
        )
    except sweep_ray.SweepError as exc:
        fail(str(exc))
    for (task, algo, seed), why in failed:
        print(f"error: cell {task} {algo} seed {seed} failed: {why}", file=sys.stderr)
    return 1 if failed else 0


def recipe_flags(argv: list[str]) -> tuple[str | None, list[str]]:
    """`--recipe NAME` in `argv` replaced by the flags it stands for, put first so that the
    flags given beside it override them: (the recipe's name or None, the flags)."""
    from mh_mujoco.learn.recipes import get_recipe

    rest, name = [], None
    items = iter(argv)
    for item in items:
        if item == "--recipe" or item.startswith("--recipe="):
            name = item.partition("=")[2] if "=" in item else next(items, None)
            if not name:
                fail("--recipe takes a recipe name (mh-mujoco recipes lists them)")
        else:
            rest.append(item)
    if name is None:
        return None, argv
    try:
        recipe = get_recipe(name)
    except UserError as exc:
        fail(str(exc))
    where = f"runs/recipes/{name}"
    flags = ["--tasks", recipe.task, "--algos", "", "--ablation", f"{recipe.task}:{recipe.variant}"]
    flags += ["--ablation-seeds", ",".join(str(seed) for seed in recipe.seeds)]
    flags += ["--episodes", str(recipe.episodes), "--num-envs", str(recipe.num_envs)]
    flags += ["--profile", recipe.profile]
    if recipe.update_every is not None:
        flags += ["--update-every", str(recipe.update_every)]
    flags += ["--out", where, "--results", f"{where}/results.json", "--plots", f"{where}/figures"]
    return name, flags + rest


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    recipe, expanded = recipe_flags(argv)
    args = parse_args(expanded)
    protocol = protocol_of(args)
    if args.dry_run:
        try:
            dry_run(args, protocol)
            sys.stdout.flush()
        except BrokenPipeError:  # `--dry-run | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    todo = [  # finished cells are never redone
        job
        for job in protocol.jobs()
        if not sweep.cell_done(protocol, sweep.cell_dir(protocol.out, job))
    ]
    trained: set[sweep.Job] = set()

    def report(job: sweep.Job, seconds: float) -> None:
        trained.add(job)
        sweep.report_cell(job, seconds)

    if args.ray and todo:
        if run_on_ray(args, protocol, todo, report):
            return 1
    elif todo:
        sweep.run_cells_here(protocol, todo, workers=args.jobs, report=report)
    results = sweep.summarise(protocol, command=stored_command(argv), trained_now=trained)
    if recipe is not None:
        results["protocol"]["recipe"] = recipe
    Path(args.results).parent.mkdir(parents=True, exist_ok=True)
    Path(args.results).write_text(json.dumps(results, indent=2) + "\n")
    for plot in sweep.plot_argvs(protocol, Path(args.plots)):
        sweep.mh(plot, log=protocol.out / "logs" / "plot.log", cwd=ROOT)
    print(f"wrote {args.results}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
