"""A bundled policy and the scripted heuristic on arenas they never saw: the transfer table.

    python tools/transfer_table.py [--policy spread_high_nearest_path_mhddpg|RUN_DIR] [--per-style 5]
        [--first-seed 9000] [--episodes 200] [--seed 100000] [--arenas-dir runs/transfer_arenas]
        [--out docs/results/transfer_bundled.json]

Makes `--per-style` arenas of each style of `mh-mujoco make-arena` (with --meshes; seeds
first-seed, first-seed + 1, ...), then runs, for each of them and for the shipped arenas,

    mh-mujoco eval assets/checkpoints/POLICY --arena FILE --episodes 200 --seed 100000 --json
    mh-mujoco eval TASK --policy heuristic --arena FILE --episodes 200 --seed 100000 --json

(TASK: the policy's task), and writes one results file with every command and its figures,
per-style means and the worst arena. The commands run in this process (`mh_mujoco.cli.main`),
exactly as typed; the file stores them with shlex.join.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import shlex
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from mh_mujoco.cli import main  # noqa: E402
from mh_mujoco.files import atomic_write_text  # noqa: E402
from mh_mujoco.sim.generate import STYLES  # noqa: E402

SHIPPED = ("low", "mid", "high", "warehouse")
KEYS = ("success_rate", "success_rate_at_0.2m", "coverage", "collisions_mean", "obstacle_hits_mean")


def run(argv: list[str]) -> dict | None:
    """`mh-mujoco ARGV` in this process: its --json object (None for a command without)."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(argv)
    if code != 0:
        raise SystemExit(f"`mh-mujoco {shlex.join(argv)}` failed with exit status {code}")
    return json.loads(buffer.getvalue()) if "--json" in argv else None


def figures(result: dict) -> dict:
    return {key: result[key] for key in KEYS}


def main_tool(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--policy",
        default="spread_high_nearest_path_mhddpg",
        help="a bundled policy (assets/checkpoints/NAME) or a run dir",
    )
    parser.add_argument("--per-style", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=9000)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=100_000)
    parser.add_argument("--arenas-dir", default="runs/transfer_arenas")
    parser.add_argument("--out", default="docs/results/transfer_bundled.json")
    args = parser.parse_args(argv)

    # a bundled policy's name, or a run dir of `mh-mujoco train`
    policy_dir = (
        Path(args.policy)
        if Path(args.policy).is_dir()
        else Path("assets/checkpoints") / args.policy
    )
    task = json.loads((policy_dir / "config.json").read_text())["task"]["name"]
    arenas_dir = Path(args.arenas_dir)
    arenas_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    targets = [(name, None, None, None) for name in SHIPPED]
    for style in STYLES:
        seeds = range(args.first_seed, args.first_seed + args.per_style)
        make = ["make-arena", "--seed", str(args.first_seed), "--count", str(args.per_style)]
        make += ["--style", style, "--meshes", "--out", str(arenas_dir), "--force"]
        start = time.perf_counter()
        run(make)
        print(f"made {args.per_style} {style} arenas in {time.perf_counter() - start:.0f} s")
        for seed in seeds:
            targets.append((str(arenas_dir / f"{style}_{seed}.xml"), style, seed, make))
    common = ["--episodes", str(args.episodes), "--seed", str(args.seed), "--json"]
    for arena, style, seed, make in targets:
        policy_argv = ["eval", str(policy_dir), "--arena", arena, *common]
        heuristic_argv = ["eval", task, "--policy", "heuristic", "--arena", arena, *common]
        policy, heuristic = run(policy_argv), run(heuristic_argv)
        rows.append(
            {
                "arena": arena,
                "style": style or "shipped",
                "seed": seed,
                "make_command": None if make is None else shlex.join(["mh-mujoco", *make]),
                "policy": {**figures(policy), "command": shlex.join(["mh-mujoco", *policy_argv])},
                "heuristic": {
                    **figures(heuristic),
                    "command": shlex.join(["mh-mujoco", *heuristic_argv]),
                },
            }
        )
        print(
            f"{arena:<40} policy {100 * policy['success_rate']:5.1f} %   heuristic "
            f"{100 * heuristic['success_rate']:5.1f} %",
            flush=True,
        )
    summary = {}
    for style in STYLES:
        part = [row for row in rows if row["style"] == style]
        summary[style] = {
            who: {
                "success_rate_mean": sum(r[who]["success_rate"] for r in part) / len(part),
                "success_rate_worst": min(r[who]["success_rate"] for r in part),
            }
            for who in ("policy", "heuristic")
        }
    generated = [row for row in rows if row["style"] != "shipped"]
    summary["all_generated"] = {
        who: {
            "success_rate_mean": sum(r[who]["success_rate"] for r in generated) / len(generated),
            "success_rate_worst": min(r[who]["success_rate"] for r in generated),
        }
        for who in ("policy", "heuristic")
    }
    result = {
        "description": (
            f"the bundled {args.policy} and the scripted heuristic on the shipped arenas and on "
            f"{args.per_style} generated arenas of each style (make-arena --meshes, seeds "
            f"{args.first_seed}..{args.first_seed + args.per_style - 1}), the policy's task with "
            f"only its arena replaced; {args.episodes} episodes from seed {args.seed}, success "
            "at 0.1 m"
        ),
        "command": shlex.join(["python", "tools/transfer_table.py", *(argv or sys.argv[1:])]),
        "date": time.strftime("%Y-%m-%d"),
        "policy": args.policy,
        "task": task,
        "episodes": args.episodes,
        "seed": args.seed,
        "summary": summary,
        "arenas": rows,
    }
    atomic_write_text(Path(args.out), json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main_tool())
