"""The leaderboard: train and score algorithms on the suite, append their cells, render the page.

    python tools/leaderboard.py run --dry-run             # every cell's commands, nothing run
    python tools/leaderboard.py run --algos maddpg --tasks spread_low_nearest --seeds 0,1,2
    python tools/leaderboard.py run --algos heuristic,random          # the scripted references
    python tools/leaderboard.py run --ray [--address HEAD:6379]       # the cells as Ray tasks
    python tools/leaderboard.py run --algos benchmarl/mappo --tasks spread_low_nearest
    python tools/leaderboard.py score --name mine --policy my_module:act --frames 600000
    python tools/leaderboard.py score --benchmarl EXPERIMENT [--benchmarl EXPERIMENT ...]
    python tools/leaderboard.py collect --results docs/results/top_levers_15k.json \
        --task spread_low_nearest --algo mhddpg   # a results file's cell, when it is this one's
    python tools/leaderboard.py merge runs/leaderboard/board.json   # cells made into another file
    python tools/leaderboard.py render                    # docs/LEADERBOARD.md and its figure

`run` trains the project's learners with `mh-mujoco train` at each suite task's budget (its
frames as `--episodes`, `mh-mujoco suite`) and evaluates them with `mh-mujoco eval` on the
suite's episodes, through `mh_mujoco.learn.sweep` (run dirs under --out; an interrupted run
resumes; `--ray` runs them as Ray tasks, `mh_mujoco.learn.sweep_ray`). Their configurations
are `CONFIGS`: one per learner, the same on every task. The references run `mh-mujoco eval TASK
--policy heuristic|random`. BenchMARL's algorithms (`benchmarl/<algo>`) train with BenchMARL's
published configuration (its shipped YAMLs) at the same budget, `python -m mh_mujoco.benchmarl`
with `experiment.max_n_frames`, and their policies are scored on the suite's episodes by `python
-m mh_mujoco.benchmarl.score` (`mh_mujoco.leaderboard_benchmarl`: one folder and two processes
per cell, on this machine, `--jobs` at a time); `--benchmarl-set KEY=VALUE` changes BenchMARL's
configuration (tiny runs), which the cell records in `changes_from_published` and keeps out of
the aggregates.

`score` evaluates an outside policy, a callable on PettingZoo observations (`module:function`
or `FILE.py:function`, `mh_mujoco/scoring.py` says what it is called with), on the suite's
fixed episodes by the project's own evaluation, and appends its row `external/<name>`; one
`--policy` per seed. `--frames` states the env frames its training used: a row counts in the
aggregates only at the suite's budget. `score --benchmarl EXPERIMENT` (one per training seed) does
the same for BenchMARL experiments trained elsewhere (a checkpoint, its experiment folder or its
save folder; `mh_mujoco/benchmarl/score.py`): the row is `benchmarl/<algo>`, on the task they
trained, with their frames and training seconds read from their checkpoints.

`collect` brings a learner's cell of a results file (tools/reproduce.py, docs/results/) into
the leaderboard when, and only when, it is the cell `run` would make: the learner's `CONFIGS`
method and B, the suite task, its budget and the evaluation protocol, checked from the file's
stored protocol, cell and training commands (`mh_mujoco.leaderboard_collect`); a mismatch is
exit 2 and one line naming what differs. The cell records its provenance (`collected_from`).

`merge` brings every cell of other leaderboard files (a sweep written to its own --json, on
this machine or on a cluster) into --json, each cell checked as `run` checks its own, with the
commands and provenance it carries; a cell already there exactly as it is is left alone, any
other cell already there is refused without --replace.

All four append to --json (docs/results/leaderboard.json; docs/FORMATS.md, "Leaderboard file") and
never replace a cell there unless --replace says so (exit 2 otherwise, nothing written).
`render` writes docs/LEADERBOARD.md (IQM and stratified bootstrap intervals across tasks, a
performance profile in docs/figures/leaderboard_profile.png) from the json alone.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mh_mujoco.cli_args import OneLineParser, fail, positive_int  # noqa: E402
from mh_mujoco.errors import UserError  # noqa: E402
from mh_mujoco.leaderboard import (  # noqa: E402
    BENCHMARL_ALGORITHMS,
    BENCHMARL_TUNED,
    LEARNERS,
    REFERENCES,
    TUNED_SUFFIX,
    add_cells,
    benchmarl_row,
    check_algorithm,
    load_board,
    make_cell,
    write_board,
)
from mh_mujoco.leaderboard_benchmarl import BenchmarlCell  # noqa: E402
from mh_mujoco.suite import EVAL_EPISODES, suite_names, suite_task  # noqa: E402

CONFIGS = {
    "ddpg": {"profile": "strong", "update_every": None, "sets": (), "recipe": None},
    "maddpg": {"recipe": "low_nearest_maddpg"},
    "mhddpg": {"recipe": "low_nearest"},
}
"""The project's configuration of each learner on every suite task: the `strong` profile (DDPG,
which has no recipe), or a named recipe's method (`mh-mujoco recipes`: its profile,
--update-every and --set changes; not its task or budget)."""
DEFAULT_JSON = "docs/results/leaderboard.json"
NUM_ENVS = 64
"""B of the learners' training (`run --num-envs`'s default; `collect` takes cells of this B)."""


def learner_config(algo: str) -> dict:
    """{profile, update_every, sets, recipe, variant} of a learner (CONFIGS)."""
    config = dict(CONFIGS[algo])
    if config["recipe"] is not None:
        from mh_mujoco.learn.recipes import get_recipe

        recipe = get_recipe(config["recipe"])
        config.update(profile=recipe.profile, update_every=recipe.update_every, sets=recipe.sets)
    config["sets"] = list(config["sets"])
    config["variant"] = f"{algo}:{','.join(config['sets'])}" if config["sets"] else algo
    return config


def names(text: str, flag: str, check) -> list[str]:
    items = [item for item in text.split(",") if item]
    if not items:
        fail(f"{flag} must name at least one")
    try:
        for item in items:
            check(item)
    except UserError as exc:
        fail(str(exc))
    return items


def protocols(args, tasks: list[str], algo: str) -> list:
    """The sweep protocols of one learner: one per training budget among `tasks`."""
    from mh_mujoco.learn import sweep

    config = learner_config(algo)
    by_episodes: dict[int, list[str]] = {}
    for task in tasks:
        entry = suite_task(task)
        frames = args.frames or entry.frames
        steps = entry.spec().episode_steps
        if frames % steps:
            fail(f"--frames {frames} is no whole number of {steps}-step episodes of {task}")
        by_episodes.setdefault(frames // steps, []).append(task)
    return [
        sweep.Protocol(
            out=Path(args.out).resolve() / algo,
            tasks=tuple(group),
            algos=(config["variant"],),
            seeds=tuple(args.seeds),
            episodes=episodes,
            eval_episodes=args.eval_episodes,
            num_envs=args.num_envs,
            profile=config["profile"],
            update_every=config["update_every"],
            cpus_per_cell=args.cpus_per_cell,
            cwd=ROOT,
        )
        for episodes, group in by_episodes.items()
    ]


def benchmarl_cells(args, tasks: list[str], algos: list[str]) -> list[BenchmarlCell]:
    """Every (task, algorithm, seed) run of the `benchmarl/<algo>` rows among `algos`."""
    from mh_mujoco.leaderboard_benchmarl import check_changes

    try:
        changes = check_changes(args.benchmarl_set)
    except UserError as exc:
        fail(str(exc))
    cells = []
    for algo in algos:
        if not algo.startswith("benchmarl/"):
            continue
        name = algo.split("/")[1]
        tuned = name.endswith(TUNED_SUFFIX)
        if tuned and changes:
            fail(
                f"{algo} is a documented configuration: drop --benchmarl-set, or set it on "
                f"{algo.removesuffix(TUNED_SUFFIX)}"
            )
        name = name.removesuffix(TUNED_SUFFIX)
        cells += [
            BenchmarlCell(
                out=Path(args.out).resolve(),
                task=task,
                algorithm=name,
                seed=seed,
                frames=args.frames or suite_task(task).frames,
                eval_episodes=args.eval_episodes,
                changes=BENCHMARL_TUNED[name].overrides if tuned else changes,
                threads=args.cpus_per_cell,
                tuned=tuned,
            )
            for task in tasks
            for seed in args.seeds
        ]
    return cells


def dry_run(args, tasks, algos) -> None:
    from mh_mujoco.learn import sweep

    board = load_board(args.json)
    for task, algo in [(t, a) for a in algos for t in tasks if a in board.get(t, {})]:
        source = board[task][algo]["source"]
        print(f"# {task} / {algo} is in {args.json} already ({source}): run needs --replace")
    for algo in algos:
        if algo in LEARNERS:
            for protocol in protocols(args, tasks, algo):
                print(
                    f"# {algo} ({protocol.algos[0]}, profile {protocol.profile}), "
                    f"{protocol.episodes} episodes, run dirs in {protocol.out}"
                )
                for job in protocol.jobs():
                    state = sweep.cell_state(protocol, sweep.cell_dir(protocol.out, job))
                    if state == "done":
                        print(f"# {job[0]} seed {job[2]}: done")
                        continue
                    train = sweep.train_argv(protocol, job, resume=state == "resume")
                    run_dir = sweep.cell_dir(protocol.out, job)
                    print(shlex.join(["mh-mujoco", *train]))
                    print(shlex.join(["mh-mujoco", *sweep.eval_argv(protocol, run_dir)]))
        elif algo in REFERENCES:
            protocol = reference_protocol(args)
            print(f"# {algo}, the scripted reference")
            for task in tasks:
                print(shlex.join(["mh-mujoco", *sweep.reference_argv(protocol, task, algo)]))
        else:
            runs = benchmarl_cells(args, tasks, [algo])
            changes = " ".join(runs[0].changes) if runs else ""
            if algo.endswith(TUNED_SUFFIX):
                configuration = f"its documented tuned configuration ({changes})"
            else:
                changed = f", changed by {changes}" if changes else ""
                configuration = f"BenchMARL's published configuration{changed}"
            print(f"# {algo}, {configuration}; scored by the project")
            for cell in runs:
                state = cell.state()
                if state == "done":
                    print(f"# {cell.task} seed {cell.seed}: done")
                    continue
                if state == "new":  # BenchMARL wants its save folder to exist
                    print(f"mkdir -p {shlex.quote(str(cell.folder))} && {cell.train_command()}")
                print(cell.score_command())


def reference_protocol(args):
    from mh_mujoco.learn import sweep

    return sweep.Protocol(out=Path(args.out).resolve(), eval_episodes=args.eval_episodes, cwd=ROOT)


def run_learners(args, tasks: list[str], algos: list[str]) -> list[tuple[str, str, dict]]:
    """Train and evaluate every learner cell (here, or on Ray); their leaderboard cells."""
    import json

    from mh_mujoco.learn import sweep

    work = [(p, job) for algo in algos for p in protocols(args, tasks, algo) for job in p.jobs()]
    todo = [(p, job) for p, job in work if not sweep.cell_done(p, sweep.cell_dir(p.out, job))]
    if args.ray and todo:
        try:
            from mh_mujoco.learn import sweep_ray
        except ImportError:
            fail("--ray needs Ray: pip install 'mh_mujoco[ray]' (or drop --ray)")
        for protocol in dict.fromkeys(p for p, _ in todo):
            jobs = [job for p, job in todo if p is protocol]
            failed = sweep_ray.run_cells(
                protocol,
                jobs,
                address=args.address,
                local_slots=args.jobs,
                retries=2,
                cost=sweep.cell_cost,
                report=sweep.report_cell,
            )
            if failed:
                fail(f"{len(failed)} cells failed, the first {failed[0][0]}: {failed[0][1]}")
    elif todo:

        def one(item) -> None:
            seconds = sweep.run_cell(*item)
            if seconds is not None:
                sweep.report_cell(item[1], seconds)

        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            list(pool.map(one, todo))
    cells: list[tuple[str, str, dict]] = []
    for algo in algos:
        for protocol in protocols(args, tasks, algo):
            for (task, _), run_dirs in sweep.grouped(protocol.out, protocol.main_jobs()).items():
                evals = [json.loads((d / "eval.json").read_text()) for d in run_dirs]
                summary = sweep.cell_summary(protocol, run_dirs)
                train = [
                    sweep.train_argv(protocol, j, resume=False)
                    for j in protocol.main_jobs()
                    if j[0] == task
                ]
                config = {
                    **learner_config(algo),
                    "num_envs": protocol.num_envs,
                    "train_commands": [shlex.join(["mh-mujoco", *a]) for a in train],
                    **resumed_runs(run_dirs),
                }
                frames = protocol.episodes * suite_task(task).spec().episode_steps
                cells.append(
                    (
                        task,
                        algo,
                        make_cell(
                            evals,
                            task=task,
                            source="train",
                            frames=frames,
                            config=config,
                            command=args.command,
                            extra={"train_wall_s_mean": summary["train_wall_s_mean"]},
                        ),
                    )
                )
    return cells


def resumed_runs(run_dirs: list[Path]) -> dict:
    """{"resumed_from": {seed: [episodes at each resume]}} for the runs that one command did
    not train straight through (a cut sweep resumes them from their checkpoints; the trainer
    makes that bit-identical to a straight run, but their wall seconds hold every leg); {} when
    every run was trained straight."""
    from mh_mujoco.learn import sweep

    resumed = {}
    for run_dir in run_dirs:
        commands = sweep.training_commands(run_dir) or []
        if not sweep.trained_straight(commands):
            legs = [c["from_episodes"] for c in commands if 0 < c["from_episodes"] < c["episodes"]]
            resumed[run_dir.name.removeprefix("s")] = legs
    return {"resumed_from": resumed} if resumed else {}


def run_benchmarl(args, tasks: list[str], algos: list[str]) -> list[tuple[str, str, dict]]:
    """Train and score every BenchMARL run here, `--jobs` at a time; their leaderboard cells."""
    from mh_mujoco.leaderboard_benchmarl import read_json, run_cell

    runs = benchmarl_cells(args, tasks, algos)

    def one(cell: BenchmarlCell) -> None:
        seconds = run_cell(cell, ROOT)
        if seconds is not None:
            print(f"{cell.task:12s} {cell.row} seed {cell.seed}: {seconds:6.0f} s", flush=True)

    try:
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            list(pool.map(one, [cell for cell in runs if cell.state() != "done"]))
    except RuntimeError as exc:
        fail(str(exc))
    groups: dict[tuple[str, str], list[BenchmarlCell]] = {}
    for cell in runs:
        groups.setdefault((cell.task, cell.row), []).append(cell)
    cells = []
    for (task, algo), group in groups.items():
        evals = [read_json(cell.folder / "eval.json") for cell in group]
        commands = [cell.train_command() for cell in group]
        cells.append((task, algo, benchmarl_cell(args, evals, commands)))
    return cells


def benchmarl_cell(args, evals: list[dict], train_commands: list[str] | None = None) -> dict:
    """The leaderboard cell of BenchMARL runs' scored evaluations (one per seed)."""
    from mh_mujoco.leaderboard_benchmarl import benchmarl_config, train_wall_s_mean

    config = benchmarl_config(evals, train_commands)
    config["checkpoints"] = [relative(Path(path)) for path in config["checkpoints"]]
    row = benchmarl_row(config["algorithm"], config["changes_from_published"])
    if row.endswith(TUNED_SUFFIX):
        config["tuned"] = BENCHMARL_TUNED[config["algorithm"]].why
    return make_cell(
        evals,
        task=evals[0]["task"],
        source="benchmarl",
        frames=evals[0]["frames"],
        config=config,
        command=args.command,
        extra={"train_wall_s_mean": train_wall_s_mean(evals)},
    )


def relative(path: Path) -> str:
    """`path` relative to the repository when it is inside it."""
    path = path.resolve()
    return (path.relative_to(ROOT) if path.is_relative_to(ROOT) else path).as_posix()


def run_references(args, tasks, algos) -> list[tuple[str, str, dict]]:
    from mh_mujoco.learn import sweep

    protocol, cells = reference_protocol(args), []
    for algo in algos:
        for task in tasks:
            evaluation = sweep.scripted_reference(protocol, task, algo)
            command = shlex.join(["mh-mujoco", *sweep.reference_argv(protocol, task, algo)])
            cells.append(
                (
                    task,
                    algo,
                    make_cell(
                        [evaluation],
                        task=task,
                        source="reference",
                        frames=None,
                        config={"policy": algo},
                        command=command,
                    ),
                )
            )
    return cells


def cmd_run(args) -> int:
    tasks = names(args.tasks, "--tasks", suite_task)
    algos = names(args.algos, "--algos", check_algorithm)
    if any(algo.startswith("external/") for algo in algos):
        fail("external/<name> rows are added by `score` (python tools/leaderboard.py score --help)")
    if args.dry_run:
        try:
            dry_run(args, tasks, algos)
            sys.stdout.flush()
        except BrokenPipeError:  # `--dry-run | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    benchmarl = [algo for algo in algos if algo.startswith("benchmarl/")]
    if benchmarl and args.ray:
        fail(
            f"{benchmarl[0]}: BenchMARL's cells run on this machine (--jobs), not on Ray; run "
            "them without --ray, the learners' cells with it"
        )
    if args.benchmarl_set and not benchmarl:
        fail(
            "--benchmarl-set changes BenchMARL's configuration: name a benchmarl/<algo> in --algos"
        )
    board = load_board(args.json)
    taken = [f"{t} / {a}" for t in tasks for a in algos if a in board.get(t, {})]
    if taken and not args.replace:
        fail(f"the leaderboard already holds {', '.join(taken)}; pass --replace to replace it")
    cells = run_learners(args, tasks, [a for a in algos if a in LEARNERS])
    cells += run_benchmarl(args, tasks, benchmarl)
    cells += run_references(args, tasks, [a for a in algos if a in REFERENCES])
    write_board(args.json, add_cells(board, cells, replace=args.replace))
    print(f"wrote {len(cells)} cells to {args.json}")
    return 0


def cmd_score(args) -> int:
    from mh_mujoco.scoring import load_callable, score_policy

    if args.benchmarl:
        return score_benchmarl(args)
    if not args.name or not args.policy:
        fail(
            "score needs --name NAME and --policy MODULE:FUNCTION (an outside callable), or "
            "--benchmarl EXPERIMENT (a BenchMARL experiment)"
        )
    tasks = names(args.tasks or ",".join(suite_names()), "--tasks", suite_task)
    algo = check_algorithm(f"external/{args.name}")
    board = load_board(args.json)
    taken = [f"{task} / {algo}" for task in tasks if algo in board.get(task, {})]
    if taken and not args.replace:
        fail(f"the leaderboard already holds {', '.join(taken)}; pass --replace to replace it")
    functions = [(name, load_callable(name)) for name in args.policy]
    cells = []
    for task in tasks:
        evals = [score_policy(task, fn, args.eval_episodes, name) for name, fn in functions]
        config = {"policies": list(args.policy)}
        cells.append(
            (
                task,
                algo,
                make_cell(
                    evals,
                    task=task,
                    source="score",
                    frames=args.frames,
                    config=config,
                    command=args.command,
                ),
            )
        )
    write_board(args.json, add_cells(board, cells, replace=args.replace))
    print(f"wrote {algo} on {len(tasks)} tasks to {args.json}")
    return 0


def score_benchmarl(args) -> int:
    """`score --benchmarl EXPERIMENT ...`: the experiments' row `benchmarl/<algo>` on the task
    they trained (one experiment per training seed)."""
    if args.name or args.policy or args.frames:
        fail(
            "--benchmarl takes the row's name (benchmarl/<algo>) and frames from the "
            "experiments; drop --name, --policy and --frames"
        )
    task = None
    if args.tasks is not None:
        tasks = names(args.tasks, "--tasks", suite_task)
        if len(tasks) > 1:
            fail(f"--tasks {args.tasks}: a BenchMARL experiment trained one task; name that one")
        task = tasks[0]
    try:
        from mh_mujoco.benchmarl.score import inspect_experiment, score_experiment
    except ImportError as exc:
        fail(f"--benchmarl needs BenchMARL ({exc}): make setup, or the README's install line")
    from mh_mujoco.leaderboard_benchmarl import check_one_cell

    check_one_cell([inspect_experiment(path, task=task) for path in args.benchmarl])  # cheap
    evals = [
        score_experiment(path, task=task, episodes=args.eval_episodes) for path in args.benchmarl
    ]
    task = evals[0]["task"]
    algo = benchmarl_row(evals[0]["algorithm"], evals[0]["changes_from_published"])
    cell = benchmarl_cell(args, evals)
    board = load_board(args.json)
    write_board(args.json, add_cells(board, [(task, algo, cell)], replace=args.replace))
    print(f"wrote {task} / {algo} ({len(evals)} seeds) to {args.json}")
    return 0


def cmd_collect(args) -> int:
    from mh_mujoco.leaderboard_collect import collect_cell

    suite_task(args.task)  # UserError listing the suite's tasks
    if args.algo not in LEARNERS:
        fail(f"--algo {args.algo!r}: collect takes a learner's cell, one of {', '.join(LEARNERS)}")
    board = load_board(args.json)
    if args.algo in board.get(args.task, {}) and not args.replace:
        fail(
            f"the leaderboard already holds {args.task} / {args.algo}; pass --replace to replace it"
        )
    results = Path(args.results)
    name = results.resolve()
    name = name.relative_to(ROOT) if name.is_relative_to(ROOT) else results
    cell = collect_cell(
        results,
        name=name.as_posix(),
        task=args.task,
        config={**learner_config(args.algo), "algo": args.algo},
        num_envs=NUM_ENVS,
        board=board,
        command=args.command,
    )
    write_board(args.json, add_cells(board, [(args.task, args.algo, cell)], replace=args.replace))
    print(f"collected {args.task} / {args.algo} from {name.as_posix()} into {args.json}")
    return 0


def cmd_merge(args) -> int:
    board = load_board(args.json)
    cells = []
    for name in args.files:
        if not Path(name).is_file():
            fail(f"{name}: no such leaderboard file")
        other = load_board(Path(name))  # UserError for a broken file or another suite
        cells += [
            (task, algo, cell)
            for task, row in other.items()
            if task not in ("suite", "protocol")
            for algo, cell in row.items()
        ]
    twice = sorted({(t, a) for t, a, _ in cells if [c[:2] for c in cells].count((t, a)) > 1})
    if twice:
        fail(f"the files give {twice[0][0]} / {twice[0][1]} more than once; merge one of them")
    same = [c for c in cells if board.get(c[0], {}).get(c[1]) == c[2]]  # merged before
    cells = [c for c in cells if c not in same]
    write_board(args.json, add_cells(board, cells, replace=args.replace))
    print(f"merged {len(cells)} cell(s) into {args.json}; {len(same)} already there as they are")
    return 0


def cmd_render(args) -> int:
    from mh_mujoco.leaderboard import profile_scores
    from mh_mujoco.leaderboard_page import page, plot_profile

    if not Path(args.json).is_file():
        fail(f"--json {args.json}: no such file (run or score writes it)")
    board = load_board(args.json)
    out, figure = Path(args.out), Path(args.figure)
    drawn = bool(profile_scores(board)[1])
    text = page(board, out, figure if drawn else None)  # the whole page before any file
    if drawn:
        plot_profile(board, figure)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}" + (f" and {figure}" if drawn else ""))
    return 0


def seeds(text: str) -> list[int]:
    try:
        values = [int(item) for item in text.split(",") if item]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be comma-separated integers, got {text!r}"
        ) from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"must be comma-separated integers >= 0, got {text!r}")
    return values


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command_name", required=True, parser_class=OneLineParser)
    every = ",".join(suite_names())
    algos = ",".join(LEARNERS + REFERENCES)
    for name, func, help_text in (
        ("run", cmd_run, "train and evaluate cells (the learners, the references)"),
        ("score", cmd_score, "score an outside policy on the suite and append its row"),
    ):
        p = sub.add_parser(name, help=help_text)
        p.set_defaults(func=func)
        p.add_argument(
            "--tasks",
            default=every if name == "run" else None,
            help="comma-separated suite tasks (default all; score --benchmarl: the one trained)",
        )
        p.add_argument(
            "--json", default=DEFAULT_JSON, help=f"the leaderboard file ({DEFAULT_JSON})"
        )
        p.add_argument("--replace", action="store_true", help="replace cells already in --json")
        p.add_argument(
            "--eval-episodes",
            type=positive_int,
            default=EVAL_EPISODES,
            help=f"evaluation episodes ({EVAL_EPISODES}; fewer is a slice: shown, not aggregated)",
        )
        p.add_argument(
            "--frames",
            type=positive_int,
            default=None,
            help="training frames (run: instead of each task's budget; score: what the outside "
            "policy trained on); a cell counts in the aggregates only at the suite's budget",
        )
    run = sub.choices["run"]
    run.add_argument(
        "--algos",
        default=algos,
        help=f"comma-separated algorithms ({algos}, benchmarl/<{'|'.join(BENCHMARL_ALGORITHMS)}>, "
        "and the documented tuned configurations "
        f"{', '.join(f'benchmarl/{name}{TUNED_SUFFIX}' for name in BENCHMARL_TUNED)})",
    )
    run.add_argument(
        "--benchmarl-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a change to BenchMARL's published configuration (a hydra override, e.g. "
        "experiment.lr=0.0003); recorded, and the cell is kept out of the aggregates",
    )
    run.add_argument("--seeds", type=seeds, default=[0, 1, 2], help="training seeds (0,1,2)")
    run.add_argument("--out", default="runs/leaderboard", help="where the run dirs go")
    run.add_argument(
        "--num-envs", type=positive_int, default=NUM_ENVS, help=f"B while training ({NUM_ENVS})"
    )
    run.add_argument("--jobs", type=positive_int, default=2, help="cells side by side here (2)")
    run.add_argument("--cpus-per-cell", type=positive_int, default=1, help="train --threads (1)")
    run.add_argument("--ray", action="store_true", help="run the cells as Ray tasks")
    run.add_argument("--address", default=None, help="with --ray: a running cluster's address")
    run.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    score = sub.choices["score"]
    score.add_argument("--name", default=None, help="the row's name: external/NAME")
    score.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="MODULE:FUNCTION",
        help="a callable on PettingZoo observations (mh_mujoco/scoring.py); one per seed",
    )
    score.add_argument(
        "--benchmarl",
        action="append",
        default=[],
        metavar="EXPERIMENT",
        help="a BenchMARL checkpoint, experiment folder or save folder "
        "(mh_mujoco/benchmarl/score.py); one per training seed; the row is benchmarl/<algo>",
    )
    p = sub.add_parser("collect", help="a learner's cell of a results file, when it matches")
    p.set_defaults(func=cmd_collect)
    p.add_argument("--results", required=True, help="a results file of tools/reproduce.py")
    p.add_argument("--task", required=True, help="the suite task of the cell")
    p.add_argument("--algo", required=True, help=f"the learner: {', '.join(LEARNERS)}")
    p.add_argument("--json", default=DEFAULT_JSON, help=f"the leaderboard file ({DEFAULT_JSON})")
    p.add_argument("--replace", action="store_true", help="replace the cell already in --json")
    p = sub.add_parser("merge", help="the cells of other leaderboard files, into --json")
    p.set_defaults(func=cmd_merge)
    p.add_argument("files", nargs="+", help="leaderboard files whose cells to add")
    p.add_argument("--json", default=DEFAULT_JSON, help=f"the leaderboard file ({DEFAULT_JSON})")
    p.add_argument("--replace", action="store_true", help="replace cells already in --json")
    p = sub.add_parser("render", help="docs/LEADERBOARD.md and its figure from --json")
    p.set_defaults(func=cmd_render)
    p.add_argument("--json", default=DEFAULT_JSON, help=f"the leaderboard file ({DEFAULT_JSON})")
    p.add_argument("--out", default="docs/LEADERBOARD.md", help="the page")
    p.add_argument("--figure", default="docs/figures/leaderboard_profile.png", help="the plot")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.command = shlex.join(["python", "tools/leaderboard.py", *argv])
    if getattr(args, "address", None) is not None and not args.ray:
        fail("--address names a Ray cluster and needs --ray")
    try:
        return args.func(args)
    except UserError as exc:
        fail(str(exc))


if __name__ == "__main__":
    raise SystemExit(main())
