"""The learners' subcommands of `mh-mujoco`: `train` and `plot`, and `eval RUN_DIR` (`evaluate`).

`register(subparsers)` adds them to the CLI's argparse subparsers; each handler returns an exit
code and raises `UserError` for a user's mistake (the CLI prints `error: ...`, exits 2).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mh_mujoco.cli_args import seed_list
from mh_mujoco.errors import UserError

# Only for --help, so that building the CLI parser does not import torch (about 1.5 s); the
# trainer validates against mhddpg.ALGORITHMS and maddpg.PROFILES (a test keeps them equal).
ALGORITHM_NAMES = ("ddpg", "maddpg", "mhddpg")
PROFILE_NAMES = ("paper", "strong", "maddpg-reference")


def cmd_train(args: argparse.Namespace) -> int:
    """`mh-mujoco train (TASK --algo ... | --recipe NAME)`: train (or resume) a run; prints its
    run dir."""
    from mh_mujoco.learn.trainer import TrainConfig, train

    method = _train_method(args)
    args.task = method["task"]  # the resolved TASK (the CLI's task-length warning reads it)
    out = Path(args.out) if args.out is not None else None
    if args.arena is not None:
        changes = arena_overrides(method["task"], args.arena)
        method["overrides"] = {**method["overrides"], **changes}
        if method.get("recipe") is not None:  # the arena is the user's, as the budget is
            method["recipe"]["changes"]["arena"] = changes["task.arena"]
        if out is None:
            stem = Path(args.arena).stem
            out = Path("runs") / f"{method['task']}_in_{stem}_{method['algo']}_s{args.seed}"
    seeds = args.seeds or ()
    if seeds and args.seed != 0:
        raise UserError("give --seed S or --seeds S1,S2,..., not both")
    if seeds and args.arena is not None and args.out is None:
        raise UserError("--seeds with --arena needs --out DIR (the seeds' run dirs DIR/s<seed>)")
    config = TrainConfig(
        **method,
        seed=args.seed,
        seeds=seeds,
        out=out,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        progress=not args.no_progress,
        physics_threads=args.threads,
        command=("mh-mujoco", *args.argv) if hasattr(args, "argv") else (),
    )
    run_dirs = train(config)
    for run_dir in run_dirs if isinstance(run_dirs, list) else [run_dirs]:
        print(run_dir)
    return 0


def _train_method(args: argparse.Namespace) -> dict:
    """TrainConfig's task, algo, profile, update_every, overrides, episodes and num_envs: from
    `--recipe NAME` (with its record, `learn.recipes.recipe_train_fields`), else TASK --algo."""
    from mh_mujoco.learn.overrides import parse_overrides

    if args.recipe is not None:
        from mh_mujoco.learn.recipes import recipe_train_fields

        return recipe_train_fields(
            args.recipe,
            task=args.task,
            algo=args.algo,
            profile=args.profile,
            update_every=args.update_every,
            sets=args.set,
            episodes=args.episodes,
            num_envs=args.num_envs,
            resume=args.resume,
        )
    if args.task is None or args.algo is None:
        raise UserError(
            f"train needs TASK and --algo ({', '.join(ALGORITHM_NAMES)}), or --recipe NAME "
            "(`mh-mujoco recipes` lists them)"
        )
    return {
        "task": args.task,
        "algo": args.algo,
        "profile": "paper" if args.profile is None else args.profile,
        "update_every": args.update_every,
        "overrides": parse_overrides(args.set),
        "episodes": 1000 if args.episodes is None else args.episodes,
        "num_envs": args.num_envs,
    }


def arena_overrides(task_name: str, arena: str) -> dict:
    """`train --arena A` as the `--set` changes it stands for: `task.arena` (a file as its
    absolute path, so that eval and --resume find it from anywhere) and, for a task that
    trains across `training_arenas`, `task.training_arenas` emptied: the run trains and is
    evaluated in A alone. UserError (the first broken rule) for an arena that does not play."""
    from mh_mujoco.arenas import with_arena
    from mh_mujoco.task import load_task

    task = load_task(task_name)
    with_arena(task, arena)  # an unknown name or a broken rule: one error, nothing written
    where = str(Path(arena).resolve()) if str(arena).endswith(".xml") else str(arena)
    changes: dict = {"task.arena": where}
    if task.training_arenas:
        changes["task.training_arenas"] = ""
    if task.arena_curriculum_rounds:
        changes["task.arena_curriculum_rounds"] = 0
    return changes


def cmd_plot(args: argparse.Namespace) -> int:
    """`mh-mujoco plot RUN_DIR... --out FILE.png`."""
    from mh_mujoco.learn.plot import plot_runs

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise UserError(f"--out must be a .png file, got {args.out!r}")
    plot_runs([Path(p) for p in args.run_dirs], out)
    print(out)
    return 0


def eval_run_dir(run_dir: Path, episodes: int, seed: int, arena: str | None = None) -> dict:
    """Evaluate a run dir's latest checkpoint (the `eval RUN_DIR` figures; writes eval.json,
    but not with `arena`)."""
    return evaluate(Path(run_dir), episodes, seed, arena=arena)


def evaluate(run_dir: Path, episodes: int, seed: int, arena: str | None = None) -> dict:
    """Evaluate a run's latest checkpoint deterministically (softmax of the logits, no noise).

    Episodes run in rounds of B = min(64, episodes) envs reset with seeds seed, seed + 1, ...
    (`mh_mujoco.evaluate.run_episodes`, the same episodes as the scripted policies' eval).
    Writes (not for an exported, weights-only run dir) and returns `eval.json`: success_rate, coverage, return_mean, return_std,
    collisions_mean, obstacle_hits_mean, episodes, seed, task, algo, checkpoint, trained_episodes.
    With `arena` (`mh-mujoco eval RUN_DIR --arena NAME|FILE.xml`) the run's task runs with only
    its arena replaced, and the result (with "arena") is returned only: eval.json stays the
    run's own figure on its own arena.
    """
    from mh_mujoco.evaluate import run_episodes, summarise
    from mh_mujoco.learn.policy import load_run_policy
    from mh_mujoco.learn.rundir import atomic_write_text

    run_dir = Path(run_dir)
    if not (isinstance(episodes, int) and episodes >= 1):
        raise UserError(f"--episodes must be a positive integer, got {episodes!r}")
    if not (isinstance(seed, int) and seed >= 0):
        raise UserError(f"--seed must be a non-negative integer, got {seed!r}")
    try:
        loaded = load_run_policy(run_dir, num_envs=min(64, episodes), seed=seed, arena=arena)
    except UserError as exc:  # torch's load_state_dict messages span several lines
        raise UserError(" ".join(str(exc).split())) from exc
    result: dict = summarise(run_episodes(loaded.env, loaded.policy, episodes, seed))
    result.update(
        {
            "seed": seed,
            "task": loaded.task,
            "algo": loaded.algo,
            "checkpoint": loaded.checkpoint.name,
            "trained_episodes": loaded.trained_episodes,
        }
    )
    if arena is not None:  # another arena's figures are not the run's: printed, never stored
        result["arena"] = arena
        return result
    if not loaded.exported:  # a bundled policy keeps the eval.json it was shipped with
        atomic_write_text(run_dir / "eval.json", json.dumps(result, indent=2) + "\n")
    return result


def register(subparsers) -> None:
    """Add `train` and `plot` to an argparse subparsers object."""
    p = subparsers.add_parser("train", help="train DDPG, MADDPG or MH-DDPG on a task")
    p.add_argument(
        "task",
        nargs="?",
        default=None,
        help="a task name in tasks/ or a path to a task file (--recipe names its own)",
    )
    p.add_argument("--algo", default=None, help=f"the learner: {', '.join(ALGORITHM_NAMES)}")
    p.add_argument(
        "--recipe",
        default=None,
        metavar="NAME",
        help="train a named recipe (`mh-mujoco recipes`): its task, learner, profile, "
        "--update-every, --set and budget; --episodes and --num-envs replace its budget",
    )
    p.add_argument(
        "--arena",
        default=None,
        metavar="NAME|FILE.xml",
        help="train (and evaluate) in this arena alone, the task's other options as they are: "
        "a shipped name, a generated one (`mh-mujoco make-arena`) or your own file; config.json "
        "records it as the --set change task.arena (default run dir runs/<task>_in_<arena>_...)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="the run's total of episodes (with --resume: train up to it; default 1000, or "
        "the recipe's)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="seed of weights, noise and episodes (default 0)"
    )
    p.add_argument(
        "--seeds",
        type=seed_list,
        default=None,
        metavar="S1,S2,...",
        help="train one run per seed in one process, their networks and updates batched "
        "(run dirs OUT/s<seed>, or each seed's default); each equals its lone --seed run up to "
        "float rounding",
    )
    p.add_argument(
        "--num-envs",
        type=int,
        default=None,
        help="B, parallel environments (default min(64, episodes))",
    )
    p.add_argument("--out", default=None, help="run dir (default runs/<task>_<algo>_s<seed>)")
    p.add_argument(
        "--resume", action="store_true", help="continue the run dir from its latest checkpoint"
    )
    p.add_argument(
        "--profile",
        default=None,
        help=f"hyper-parameters: {', '.join(PROFILE_NAMES)} (default paper, or the recipe's)",
    )
    p.add_argument(
        "--update-every",
        type=int,
        default=None,
        help="transitions of a level between its update rounds (default: the profile's)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="change one field of the profile (twin_critics=False) or, as reward.FIELD, of the "
        "task's reward (reward.credit=shared), for this run (repeatable; kept in config.json)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=10_000,
        metavar="EPISODES",
        help="checkpoint after the round that crosses each multiple of this many episodes, at "
        "the end and at least every 5 minutes (default 10000); a kill loses at most this much",
    )
    p.add_argument(
        "--eval-every",
        type=int,
        default=None,
        metavar="EPISODES",
        help="evaluate the greedy policy on the validation episodes (reset seeds 50000 on, "
        "never the test seeds) after the round that crosses each multiple of EPISODES, into "
        "the run dir's evals.csv (default: never; --resume keeps the run's own)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=None,
        metavar="N",
        help="validation episodes per evaluation (default 64)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=0,
        metavar="N",
        help="threads of MuJoCo's batch (default 0: one per CPU); the results do not depend on it",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_train)

    p = subparsers.add_parser("plot", help="learning curves (return, success) of run dirs")
    p.add_argument(
        "run_dirs", nargs="+", metavar="RUN_DIR", help="run dirs; seeds of one task+algo are pooled"
    )
    p.add_argument("--out", required=True, help="the .png to write")
    p.set_defaults(func=cmd_plot)
