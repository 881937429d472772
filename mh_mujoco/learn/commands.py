"""The learners' subcommands of `mh-mujoco`: `train` and `plot`, and `eval RUN_DIR`.

`register(subparsers)` adds them to the CLI's argparse subparsers; each handler returns an exit
code and raises `UserError` for a user's mistake (the CLI prints `error: ...`, exits 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.learn.maddpg import PROFILES
from mh_mujoco.learn.mhddpg import ALGORITHMS


def cmd_train(args: argparse.Namespace) -> int:
    """`mh-mujoco train TASK --algo ...`: train (or resume) a run; prints its run dir."""
    from mh_mujoco.learn.trainer import TrainConfig, train

    config = TrainConfig(
        task=args.task,
        algo=args.algo,
        episodes=args.episodes,
        seed=args.seed,
        num_envs=args.num_envs,
        out=Path(args.out) if args.out is not None else None,
        resume=args.resume,
        profile=args.profile,
        update_every=args.update_every,
        progress=not args.no_progress,
    )
    run_dir = train(config)
    print(run_dir)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """`mh-mujoco plot RUN_DIR... --out FILE.png`."""
    from mh_mujoco.learn.plot import plot_runs

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise UserError(f"--out must be a .png file, got {args.out!r}")
    plot_runs([Path(p) for p in args.run_dirs], out)
    print(out)
    return 0


def eval_run_dir(run_dir: Path, episodes: int, seed: int) -> dict:
    """Evaluate a run dir's latest checkpoint (the `eval RUN_DIR` figures; writes eval.json)."""
    from mh_mujoco.learn.trainer import evaluate

    return evaluate(Path(run_dir), episodes, seed)


def register(subparsers) -> None:
    """Add `train` and `plot` to an argparse subparsers object."""
    p = subparsers.add_parser("train", help="train DDPG, MADDPG or MH-DDPG on a task")
    p.add_argument("task", help="a task name in tasks/ or a path to a task file")
    p.add_argument("--algo", required=True, help=f"the learner: {', '.join(ALGORITHMS)}")
    p.add_argument(
        "--episodes",
        type=int,
        default=1000,
        help="the run's total of episodes (with --resume: train up to it; default 1000)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="seed of weights, noise and episodes (default 0)"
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
        default="paper",
        help=f"hyper-parameters: {', '.join(PROFILES)} (default paper)",
    )
    p.add_argument(
        "--update-every",
        type=int,
        default=None,
        help="transitions of a level between its update rounds (default: the profile's)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_train)

    p = subparsers.add_parser("plot", help="learning curves (return, success) of run dirs")
    p.add_argument(
        "run_dirs", nargs="+", metavar="RUN_DIR", help="run dirs; seeds of one task+algo are pooled"
    )
    p.add_argument("--out", required=True, help="the .png to write")
    p.set_defaults(func=cmd_plot)
