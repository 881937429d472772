"""The `mh-mujoco` command (its contract is the README's command-line section).

A user's mistake (unknown task, non-conforming arena, bad flag, corrupt file) prints one
`error: ...` line on stderr and exits with status 2; it never shows a traceback. A `train`,
`eval` or `rollout` whose task is too short for its arena prints one `warning: ...` line on
stderr when it is done (after its output, so that a refused command still prints one line).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mh_mujoco.cli_args import positive_int as _positive_int
from mh_mujoco.cli_args import seed as _seed
from mh_mujoco.errors import UserError

EXIT_USAGE = 2
TASK_ARGUMENTS = {"train": "task", "eval": "target", "rollout": "target"}
"""The commands that load a task, and the argument naming it (a task, or a run dir)."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"error: {message} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _print_json(payload: dict) -> None:
    print(json.dumps(payload, indent=2, sort_keys=False))


# -- tasks -----------------------------------------------------------------------------------
def cmd_tasks(args: argparse.Namespace) -> int:
    from mh_mujoco.task import registered_tasks

    rows = []
    for name, registered in registered_tasks().items():
        task = registered.task
        rows.append(
            {
                "name": name,
                "file": f"tasks/{registered.file.name}",
                "description": registered.description,
                "arena": task.arena,
                "robot": task.robot,
                "num_robots": task.num_robots,
                "num_goals": task.num_goals,
                "num_levels": task.num_levels,
                "horizons": [level.horizon for level in task.levels],
                "sensitivities": [level.sensitivity for level in task.levels],
                "episode_steps": task.episode_steps,
            }
        )
    if args.json:
        _print_json({"tasks": rows})
        return 0
    width = max(len("name"), *(len(row["name"]) for row in rows))
    print(
        f"{'name':<{width}} {'arena':<10} {'robot':<11} {'N':>2} {'M':>2} {'K':>2}  "
        f"{'horizons':<9} description"
    )
    for row in rows:
        print(
            f"{row['name']:<{width}} {row['arena']:<10} {row['robot']:<11} {row['num_robots']:>2} "
            f"{row['num_goals']:>2} {row['num_levels']:>2}  {str(row['horizons']):<9} "
            f"{row['description'].splitlines()[0] if row['description'] else ''}"
        )
    return 0


# -- recipes ---------------------------------------------------------------------------------
def cmd_recipes(args: argparse.Namespace) -> int:
    from mh_mujoco.learn.recipes import RECIPES, SUCCESS_KEY, recipe_row

    rows = [recipe_row(recipe) for recipe in RECIPES.values()]
    if args.json:
        _print_json({"recipes": rows})
        return 0
    print(f"{'name':<20} {'task':<26} {'algo':<7} {'profile':<8} {'budget':<32} success@0.1m")
    for row in rows:
        budget = f"{row['episodes']} episodes x {len(row['seeds'])} seeds, B {row['num_envs']}"
        figure = "-" if row[SUCCESS_KEY] is None else f"{100 * row[SUCCESS_KEY]:.1f} %"
        print(
            f"{row['name']:<20} {row['task']:<26} {row['algo']:<7} {row['profile']:<8} "
            f"{budget:<32} {figure}"
        )
        print(f"    overrides: {row['overrides'] or '(none)'}")
        print(f"    results:   {row['results'] or '(none)'}")
    return 0


# -- suite -----------------------------------------------------------------------------------
def cmd_suite(args: argparse.Namespace) -> int:
    from mh_mujoco.suite import eval_protocol, suite_listing

    listing = {**suite_listing(), "protocol": eval_protocol()}
    if args.json:
        _print_json(listing)
        return 0
    protocol = listing["protocol"]
    print(f"{listing['suite']} version {listing['version']}")
    print(f"{'task':<26} {'arena':<10} {'kind':<8} {'frames':>9} {'episodes':>9}  fingerprint")
    for row in listing["tasks"]:
        print(
            f"{row['task']:<26} {row['arena']:<10} {row['kind']:<8} {row['frames']:>9,} "
            f"{row['episodes']:>9,}  {row['fingerprint']}"
        )
    radii = ", ".join(f"{radius} m" for radius in protocol["success_radii_m"])
    print(
        f"evaluation: {protocol['episodes']} episodes from seed {protocol['seed']} (rounds of "
        f"{protocol['round_envs']} envs); success at {radii}; score {protocol['score']}"
    )
    return 0


# -- check-arena -----------------------------------------------------------------------------
def cmd_check_arena(args: argparse.Namespace) -> int:
    from mh_mujoco.sim.arena import check_arena

    issues = check_arena(args.file)
    if args.json:
        _print_json(
            {
                "file": str(args.file),
                "ok": not issues,
                "issues": [
                    {"rule": i.rule, "element": i.element, "message": i.message} for i in issues
                ],
            }
        )
    elif not issues:
        print(f"{args.file}: ok")
    if issues:
        if not args.json:
            for issue in issues:
                print(f"error: {args.file}: {issue}", file=sys.stderr)
        return EXIT_USAGE
    return 0


# -- eval ------------------------------------------------------------------------------------
def cmd_eval(args: argparse.Namespace) -> int:
    target = Path(args.target)
    if target.is_dir():
        if args.policy is not None:
            raise UserError(
                "--policy applies to a TASK; a RUN_DIR is evaluated with its trained policy"
            )
        try:
            from mh_mujoco.learn.commands import eval_run_dir
        except ImportError as exc:
            raise UserError(f"evaluating a run dir needs the learners ({exc})") from exc
        summary = eval_run_dir(target, args.episodes, args.seed, arena=args.arena)
    else:
        if args.policy is None:
            raise UserError(
                f"{args.target!r} is not a run dir; to evaluate a task pass --policy {{random,heuristic}}"
            )
        summary = evaluate_scripted(
            args.target, args.policy, args.episodes, args.seed, arena=args.arena
        )
    if args.json:
        _print_json(summary)
    else:
        width = max(len(key) for key in summary)
        for key, value in summary.items():
            print(f"{key:>{width}}: {value}")
    return 0


def evaluate_scripted(
    task_name: str, policy_name: str, episodes: int, seed: int, arena: str | None = None
) -> dict:
    """Success and friends of a scripted policy on a task (the flat real level); with `arena`,
    the task with only its arena replaced (the result then names it)."""
    from mh_mujoco.evaluate import run_episodes, summarise
    from mh_mujoco.policies import scripted_env_policy

    task = task_name if arena is None else _task_with_arena(task_name, arena)
    env, policy = scripted_env_policy(task, policy_name, min(episodes, 64), seed)
    summary = summarise(run_episodes(env, policy, episodes, seed))
    named = {} if arena is None else {"arena": arena}
    return {"task": env.task.name, "policy": policy_name, "seed": seed, **named, **summary}


def _task_with_arena(task_name, arena: str):
    """The TaskSpec of a task name or file with only its arena replaced (UserError if bad)."""
    from mh_mujoco.arenas import with_arena
    from mh_mujoco.task import load_task

    return with_arena(load_task(task_name), arena)


# -- make-arena ------------------------------------------------------------------------------
def cmd_make_arena(args: argparse.Namespace) -> int:
    """`mh-mujoco make-arena --seed S [--style ...] [--meshes] [--tries K] [--count N] --out
    FILE.xml | DIR`: generate arenas that pass check-arena and play (`mh_mujoco.arenas`)."""
    from mh_mujoco.arenas import arena_name, generate_arena
    from mh_mujoco.files import atomic_write_text

    out = Path(args.out)
    if args.count is None:
        if out.suffix != ".xml" or out.is_dir():
            raise UserError(f"--out must be an .xml file (or a directory with --count), got {out}")
        targets = [(args.seed, out)]
    else:
        if out.suffix == ".xml" or out.is_file():
            raise UserError(f"--count N writes N files into a directory; --out {out} is a file")
        targets = [
            (seed, out / f"{arena_name(args.style, seed)}.xml")
            for seed in range(args.seed, args.seed + args.count)
        ]
    existing = [str(path) for _, path in targets if path.exists()]
    if existing and not args.force:
        raise UserError(f"{existing[0]} exists; remove it, name another --out, or pass --force")
    if not targets[0][1].parent.exists() and args.count is None:
        raise UserError(f"--out {out}: directory {out.parent} does not exist")
    made = [
        (path, generate_arena(seed, args.style, args.meshes, args.tries)) for seed, path in targets
    ]  # every arena first: a refused one leaves nothing written
    if args.count is not None:
        out.mkdir(parents=True, exist_ok=True)
    for path, arena in made:
        atomic_write_text(path, arena.xml)
        check = arena.check
        print(
            f"wrote {path}: {arena.style} arena, seed {arena.seed} (draw {arena.draw}); heuristic "
            f"{100 * check.heuristic_success:.1f} % of {check.episodes} check episodes; farthest "
            f"goal {check.farthest_goal_m:.1f} m of the {check.reach_m:.1f} m a 40-step episode "
            "covers"
        )
    return 0


# -- bench -----------------------------------------------------------------------------------
def cmd_bench(args: argparse.Namespace) -> int:
    from mh_mujoco.bench import run_bench

    result = run_bench(quick=args.quick, num_envs=args.num_envs)
    if args.json:
        _print_json(result)
    else:
        for key, value in result.items():
            print(f"{key:>32}: {value:.4g}" if isinstance(value, float) else f"{key:>32}: {value}")
    return 0


# -- parser ----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mh-mujoco", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("tasks", help="list the registered tasks")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_tasks)

    p = sub.add_parser("recipes", help="list the named recipes (train --recipe NAME)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_recipes)

    p = sub.add_parser("suite", help="list the benchmark suite: tasks, budgets, protocol")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_suite)

    p = sub.add_parser("check-arena", help="check an arena MJCF file against docs/ARENAS.md")
    p.add_argument("file", help="the arena .xml")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_check_arena)

    p = sub.add_parser("eval", help="evaluate a run dir, or a task with a scripted policy")
    p.add_argument("target", help="RUN_DIR, or a TASK name / task file")
    p.add_argument("--policy", choices=("random", "heuristic"), help="scripted policy for a TASK")
    p.add_argument(
        "--episodes", type=_positive_int, default=50, help="episodes to run (default 50)"
    )
    p.add_argument("--seed", type=_seed, default=0, help="seed of the evaluation episodes")
    p.add_argument(
        "--arena",
        default=None,
        metavar="NAME|FILE.xml",
        help="run the task (or the run's task) with only its arena replaced: a shipped arena "
        "or an arena file; prints the figures, never writes the run's eval.json",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser(
        "make-arena", help="generate arenas that pass check-arena and the heuristic's 95 %% check"
    )
    p.add_argument("--seed", type=_seed, required=True, help="the layout's seed (>= 0)")
    p.add_argument(
        "--style",
        choices=("doors", "pillars", "aisles", "mixed"),
        default="mixed",
        help="walls with doors, a pillar field, warehouse aisles, or a door wall with scattered "
        "obstacles (default mixed)",
    )
    p.add_argument(
        "--meshes", action="store_true", help="use the convex meshes of assets/meshes/ too"
    )
    p.add_argument(
        "--tries",
        type=_positive_int,
        default=10,
        metavar="K",
        help="draws of the seed to try before refusing (default 10): draw d uses "
        "numpy.random.default_rng([SEED, d])",
    )
    p.add_argument(
        "--count",
        type=_positive_int,
        default=None,
        metavar="N",
        help="make N arenas, seeds SEED..SEED+N-1, as --out DIR/<style>_<seed>.xml",
    )
    p.add_argument("--out", required=True, help="FILE.xml, or a directory with --count")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=cmd_make_arena)

    p = sub.add_parser("bench", help="env (and learner) speed, against raw mujoco.batch and mpe2")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quick", action="store_true", help="short timings (for smoke tests)")
    p.add_argument("--num-envs", type=_positive_int, default=64, help="B (default 64)")
    p.set_defaults(func=cmd_bench)

    for module in (
        "mh_mujoco.learn.commands",
        "mh_mujoco.learn.export",
        "mh_mujoco.rollout_cli",
        "mh_mujoco.demo",
    ):
        _register_optional(module, sub)
    return parser


def _register_optional(module_name: str, subparsers) -> None:
    """Add the subcommands of a module that may be absent (`register(subparsers)`)."""
    import importlib

    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        return
    module.register(subparsers)


def _command_task(args: argparse.Namespace):
    """The TaskSpec a command ran (its task, or its run dir's), or None."""
    from mh_mujoco.task import TaskSpec, load_task

    argument = TASK_ARGUMENTS.get(getattr(args, "command", ""))
    if argument is None:
        return None
    target = Path(getattr(args, argument))
    if not target.is_dir():
        task = load_task(str(target))
    else:
        try:
            task = TaskSpec.from_dict(json.loads((target / "config.json").read_text())["task"])
        except (OSError, ValueError, KeyError, TypeError):
            return None  # the command itself has read it; nothing to check
    arena = getattr(args, "arena", None)
    return task if arena is None else _task_with_arena(task, arena)


def warn_task_length(args: argparse.Namespace) -> None:
    """Print one `warning: ...` line on stderr when the command's episode is too short for its
    arena (`mh_mujoco.sim.reach`)."""
    from mh_mujoco.sim.reach import task_length_warning

    try:
        task = _command_task(args)
        warning = None if task is None else task_length_warning(task)
    except UserError:  # the command has loaded it already: only a file changed since fails
        return
    if warning is not None:
        print(f"warning: {' '.join(warning.split())}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # train records its command
    try:
        code = int(args.func(args) or 0)
        if code == 0:
            warn_task_length(args)
        return code
    except UserError as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)  # always one line
        return EXIT_USAGE
    except BrokenPipeError:  # `mh-mujoco ... | head`
        return 0
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


def run_task_script(task) -> None:
    """What a task file runs as a script: train a task headless (MH-DDPG unless --algo says).

    `python FILE.py [flags]` for a file with one TASK; `python FILE.py NAME [flags]` for a family
    file (its FAMILY), whose bare `python FILE.py` (or --help) prints the family's table.
    """
    from mh_mujoco.task import TASKS_DIR, TaskFamily

    target, argv = sys.argv[0], sys.argv[1:]
    if isinstance(task, TaskFamily):
        if not argv or argv[0] in ("-h", "--help"):
            print(f"usage: python {target} NAME [mh-mujoco train flags]\n{task.listing()}")
            raise SystemExit(0)
        if argv[0].startswith("-"):
            print(
                f"error: name the task first: python {target} NAME [flags]; its tasks: "
                f"{', '.join(task.tasks)}",
                file=sys.stderr,
            )
            raise SystemExit(EXIT_USAGE)
        registered = Path(target).resolve().parent == TASKS_DIR and argv[0] in task.tasks
        target, argv = (argv[0] if registered else f"{target}:{argv[0]}"), argv[1:]
    if "--algo" not in argv:
        argv = ["--algo", "mhddpg", *argv]
    raise SystemExit(main(["train", target, *argv]))


if __name__ == "__main__":
    raise SystemExit(main())
