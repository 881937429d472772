"""`mh-mujoco demo`: the front door. A bundled MH-DDPG policy, evaluated, rolled out, filmed.

    mh-mujoco demo [--policy NAME] [--out DIR] [--episodes N] [--arena NAME|FILE.xml]

1. loads `assets/checkpoints/NAME/` (a weights-only run dir, `learn.export`) and prints the
   figures it was shipped with (its eval.json, from tools/reproduce.py);
2. re-evaluates it on other seeds, beside the scripted heuristic on the same episodes;
3. writes a rollout file and an mp4 of it, and the heuristic's for comparison;
4. prints how to open them in the viewer.

With --arena (a user's arena file, a generated one or a shipped name), steps 2-4 play the
policy's task with only its arena replaced.

Nothing is overwritten: each demo writes a new `runs/demo/<time>/` unless --out names a new or
empty directory.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from mh_mujoco.cli_args import positive_int
from mh_mujoco.errors import UserError
from mh_mujoco.task import ASSETS_DIR

CHECKPOINTS_DIR = ASSETS_DIR / "checkpoints"
DEFAULT_POLICY = "spread_high_nearest_path_arenas_mhddpg"
"""The bundled one policy: MH-DDPG (recipe `arenas_nearest_path`, seed 0, 15,000 episodes)
trained across the four shipped arenas without telling any robot its goal, evaluated in high;
its figures on every shipped arena and on generated ones are docs/RESULTS.md's "Generalisation"
(`docs/results/generalisation.json`). `--arena` plays it anywhere else."""
DEMO_SEED = 7  # not EVAL_SEED (the bundled eval's seed): the re-evaluation sees other episodes


def bundled_policies() -> list[str]:
    """Names of the policies under assets/checkpoints/."""
    if not CHECKPOINTS_DIR.is_dir():
        return []
    return sorted(p.name for p in CHECKPOINTS_DIR.iterdir() if (p / "config.json").is_file())


def _output_dir(out: str | None) -> Path:
    if out is None:
        path = Path("runs") / "demo" / time.strftime("%Y%m%d-%H%M%S")
        suffix = 1
        while path.exists():  # two demos in one second
            path = path.with_name(f"{path.name.split('.')[0]}.{suffix}")
            suffix += 1
    else:
        path = Path(out)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise UserError(f"--out {path} exists and is not an empty directory; name a new one")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {path}: {exc.strerror}") from exc
    return path


def _figures(result: dict) -> str:
    return (
        f"success {result['success_rate']:.2f}  coverage {result['coverage']:.2f}  "
        f"return {result['return_mean']:.1f}  worst-goal distance (median) "
        f"{result['worst_goal_distance_median_m']:.2f} m"
    )


def cmd_demo(args: argparse.Namespace) -> int:
    from mh_mujoco.cli import _task_with_arena, build_parser, evaluate_scripted
    from mh_mujoco.learn.commands import evaluate

    names = bundled_policies()
    if args.policy not in names:
        raise UserError(
            f"no bundled policy {args.policy!r}; bundled: {', '.join(names) or '(none)'}"
        )
    policy_dir = CHECKPOINTS_DIR / args.policy
    shipped = json.loads((policy_dir / "eval.json").read_text())
    if args.arena is not None:
        _task_with_arena(shipped["task"], args.arena)  # a bad arena: one error, nothing made
    out = _output_dir(args.out)
    print(
        f"policy {args.policy}: {shipped['algo']} on {shipped['task']}, "
        f"{shipped['trained_episodes']} training episodes"
    )
    rows = [(f"shipped eval ({shipped['episodes']} episodes, seed {shipped['seed']})", shipped)]
    result = evaluate(policy_dir, args.episodes, DEMO_SEED, arena=args.arena)
    where = "" if args.arena is None else f" on arena {args.arena}"
    rows.append((f"re-evaluated{where} ({args.episodes} episodes, seed {DEMO_SEED})", result))
    heuristic = evaluate_scripted(
        shipped["task"], "heuristic", args.episodes, DEMO_SEED, arena=args.arena
    )
    rows.append(("scripted heuristic, the same episodes", heuristic))
    width = max(len(label) for label, _ in rows)
    for label, figures in rows:
        print(f"  {label:<{width}}  {_figures(figures)}")
    parser = build_parser()
    for label, target in (("policy", str(policy_dir)), ("heuristic", shipped["task"])):
        argv = ["rollout", target, "--episodes", "4", "--seed", str(DEMO_SEED)]
        argv += ["--out", str(out / f"{label}.rollout.npz"), "--video", str(out / f"{label}.mp4")]
        if label == "heuristic":
            argv += ["--policy", "heuristic"]
        if args.arena is not None:
            argv += ["--arena", args.arena]
        rollout_args = parser.parse_args(argv)
        rollout_args.func(rollout_args)
    exe = sys.argv[0] if Path(sys.argv[0]).name == "mh-mujoco" else "mh-mujoco"
    print(f"open the rollouts in the viewer:  {exe} view {out}   (then http://127.0.0.1:8080)")
    print(f"or play the videos:               {out / 'policy.mp4'}  {out / 'heuristic.mp4'}")
    return 0


def register(subparsers) -> None:
    """Add `demo` to an argparse subparsers object."""
    p = subparsers.add_parser("demo", help="evaluate, roll out and film a bundled MH-DDPG policy")
    p.add_argument(
        "--policy",
        default=DEFAULT_POLICY,
        help=f"a policy in assets/checkpoints/ (default {DEFAULT_POLICY})",
    )
    p.add_argument("--out", default=None, help="a new directory (default runs/demo/<time>/)")
    p.add_argument(
        "--episodes", type=positive_int, default=200, help="evaluation episodes (default 200)"
    )
    p.add_argument(
        "--arena",
        default=None,
        metavar="NAME|FILE.xml",
        help="play the policy (and the heuristic) on another arena: your own file, a generated "
        "one (`mh-mujoco make-arena`) or a shipped name",
    )
    p.set_defaults(func=cmd_demo)
