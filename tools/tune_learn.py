"""Train + evaluate one configuration and print one JSON line (learner tuning experiments).

    python tools/tune_learn.py TASK ALGO EPISODES [--profile P] [--set key=value ...]
        [--seed S] [--eval-episodes E] [--anchor]

TASK: a task name or `easy` (one robot, one goal, the low arena: tests/test_learn_learns.py).
`--set` overrides any Profile field (int/float/None/bool parsed); the result records the
overrides, the training wall time and `eval` (deterministic policy) of the final checkpoint,
plus the training success of the last 10 % of episodes.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import mh_mujoco  # noqa: F401  (sets MUJOCO_GL)
from mh_mujoco.learn.commands import evaluate
from mh_mujoco.learn.maddpg import PROFILES
from mh_mujoco.learn.overrides import parse_value
from mh_mujoco.learn.trainer import TrainConfig, train
from mh_mujoco.task import TaskSpec, load_task

EASY = TaskSpec(name="easy_one_robot", arena="low", num_robots=1, num_goals=1)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("task")
    parser.add_argument("algo")
    parser.add_argument("episodes", type=int)
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--anchor", action="store_true")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--keep", type=Path, help="train into this run dir and keep it")
    args = parser.parse_args()
    task = EASY if args.task == "easy" else load_task(args.task)
    if args.anchor:
        task = dataclasses.replace(task, anchor=True)
    overrides = dict(item.split("=", 1) for item in args.set)
    overrides = {k: parse_value(v) for k, v in overrides.items()}
    name = args.profile
    if overrides:
        name = "tune"
        PROFILES[name] = dataclasses.replace(PROFILES[args.profile], name=name, **overrides)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep if args.keep is not None else Path(tmp) / "run"
        start = time.perf_counter()
        train(
            TrainConfig(
                task=task,
                algo=args.algo,
                episodes=args.episodes,
                seed=args.seed,
                num_envs=args.num_envs,
                out=out,
                profile=name,
                progress=False,
                checkpoint_seconds=1e9,
                checkpoint_every=10**9,
            )
        )
        wall = time.perf_counter() - start
        with (out / "metrics.csv").open() as handle:
            rows = list(csv.DictReader(handle))
        tail = rows[-max(1, len(rows) // 10) :]
        train_success = sum(float(r["success"]) for r in tail) / len(tail)
        result = evaluate(out, args.eval_episodes, 123)
    print(
        json.dumps(
            {
                "task": args.task + ("+anchor" if args.anchor else ""),
                "algo": args.algo,
                "episodes": args.episodes,
                "seed": args.seed,
                "profile": args.profile,
                "set": overrides,
                "wall_s": round(wall, 1),
                "train_success_last10pct": round(train_success, 3),
                "eval_success": result["success_rate"],
                "eval_coverage": round(result["coverage"], 3),
                "eval_return": round(result["return_mean"], 1),
                "eval_success_0.3": result["success_rate_at_0.3m"],
                "eval_worst_goal_m": round(result["worst_goal_distance_median_m"], 3),
            }
        )
    )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
