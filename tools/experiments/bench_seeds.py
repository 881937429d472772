"""Seed-runs per second of `train --seeds` against lone runs of an older checkout, side by side
in the order old, new, old (the time-to-solve check of docs/BENCHMARKS.md, "Seeds batched").

    python tools/experiments/bench_seeds.py --old-checkout DIR [--episodes 640] [--seeds 0,1,2]
        [--variant NAME=SET,SET ...] [--out FILE.json]

DIR is a checkout of the older commit (`git worktree add DIR 17a22cc`); its package is run with
this environment's Python and libraries. Each measurement is a fresh `mh-mujoco train` process
of the high configuration (`recipes.HIGH_SETS`, the strong profile, update_every 16, B = 64):
the old checkout trains one seed, each variant of this checkout all --seeds in one process
(and with --also-lone the first seed alone)
(`--variant bf16=hidden_precision=bfloat16`; the default variants: "float32", no change, and
"bfloat16"). Reported per run: the process's wall seconds and the training's own (`wall_s` of
the last metrics row); `seed_runs_per_s_over_old` divides a variant's seeds per training second
by the old runs' mean 1 per training second.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from mh_mujoco.learn.recipes import HIGH_SETS  # noqa: E402

TRAIN = [
    "train",
    "spread_high_nearest_path",
    "--algo",
    "mhddpg",
    "--profile",
    "strong",
    "--update-every",
    "16",
    "--num-envs",
    "64",
    "--no-progress",
    *[arg for change in HIGH_SETS for arg in ("--set", change)],
]
LAUNCH = "import sys; from mh_mujoco.cli import main; sys.exit(main(sys.argv[1:]))"


def _train(checkout: Path, args: list[str], out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", LAUNCH, *TRAIN, *args], cwd=checkout, env=env, check=True)
    process_s = time.perf_counter() - start
    dirs = sorted(out.glob("s*")) if (out / "s0").exists() or not out.exists() else [out]
    dirs = [d for d in dirs if (d / "metrics.csv").exists()] or [out]
    last = (dirs[0] / "metrics.csv").read_text().strip().splitlines()[-1]
    return {"process_s": process_s, "train_s": float(last.split(",")[-1]), "runs": len(dirs)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--old-checkout", required=True, type=Path)
    parser.add_argument("--episodes", type=int, default=640)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument(
        "--variant",
        action="append",
        default=None,
        metavar="NAME=SET,SET",
        help="a named list of --set changes for this checkout's batched run (repeatable)",
    )
    parser.add_argument(
        "--also-lone",
        action="store_true",
        help="also time this checkout's lone first seed with each variant (what batching adds)",
    )
    parser.add_argument("--out", type=Path, default=None, help="write the figures here")
    args = parser.parse_args()
    variants = {"float32": [], "bfloat16": ["hidden_precision=bfloat16"]}
    if args.variant:
        variants = {}
        for item in args.variant:
            name, _, sets = item.partition("=")
            variants[name] = [s for s in sets.split(",") if s]
    episodes = ["--episodes", str(args.episodes)]
    seeds = args.seeds.split(",")
    results: dict = {"old": [], "new": {}, "new_lone": {}}
    with tempfile.TemporaryDirectory() as scratch:
        scratch_dir = Path(scratch)

        def old(index: int) -> None:
            out = scratch_dir / f"old{index}"
            results["old"].append(
                _train(
                    args.old_checkout.resolve(),
                    [*episodes, "--seed", seeds[0], "--out", str(out)],
                    out,
                )
            )

        old(0)
        for name, sets in variants.items():
            out = scratch_dir / f"new_{name}"
            changes = [arg for change in sets for arg in ("--set", change)]
            run = [*episodes, "--seeds", args.seeds, "--out", str(out), *changes]
            results["new"][name] = _train(ROOT, run, out)
            if args.also_lone:
                out = scratch_dir / f"lone_{name}"
                run = [*episodes, "--seed", seeds[0], "--out", str(out), *changes]
                results["new_lone"][name] = _train(ROOT, run, out)
        old(1)
    old_train = sum(r["train_s"] for r in results["old"]) / len(results["old"])
    for figures in results["new"].values():
        figures["seed_runs_per_s_over_old"] = len(seeds) * old_train / figures["train_s"]
    for figures in results["new_lone"].values():
        figures["seed_runs_per_s_over_old"] = old_train / figures["train_s"]
    results.update(
        command=shlex.join(["python", "tools/experiments/bench_seeds.py", *sys.argv[1:]]),
        episodes=args.episodes,
        seeds=seeds,
        old_commit=subprocess.run(
            ["git", "-C", str(args.old_checkout), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
        ).stdout.strip(),
        load_average=os.getloadavg(),
        cpus=os.cpu_count(),
    )
    text = json.dumps(results, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
