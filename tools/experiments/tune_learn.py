"""Train + evaluate one configuration and print one JSON line (learner tuning experiments).

    python tools/experiments/tune_learn.py TASK ALGO EPISODES [--profile P] [--set key=value ...]
        [--seed S] [--eval-episodes E] [--anchor]

TASK: a task name or `easy` (one robot, one goal, the low arena: tests/test_learn_learns.py).
`--set` changes a Profile field, `reward.FIELD` or `task.FIELD` for this run, as `mh-mujoco
train --set` does (`mh_mujoco.learn.overrides`); the result records the overrides, the training
wall time and `eval` (deterministic policy, 200 episodes from seed 123, the episodes of
tests/test_learn_learns.py) of the final checkpoint, plus the training success of the last 10 %
of episodes.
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
from mh_mujoco.errors import UserError
from mh_mujoco.learn.commands import evaluate
from mh_mujoco.learn.overrides import parse_overrides
from mh_mujoco.learn.trainer import TrainConfig, resolve_profile, train
from mh_mujoco.task import TaskSpec, load_task

EASY = TaskSpec(name="easy_one_robot", arena="low", num_robots=1, num_goals=1)


def main() -> int:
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
    try:
        task = EASY if args.task == "easy" else load_task(args.task)
        if args.anchor:
            task = dataclasses.replace(task, anchor=True)
        overrides = parse_overrides(args.set)  # train applies them (kept in config.json)
        config = TrainConfig(
            task=task,
            algo=args.algo,
            episodes=args.episodes,
            seed=args.seed,
            num_envs=args.num_envs,
            profile=args.profile,
            overrides=overrides,
            progress=False,
            checkpoint_seconds=1e9,
            checkpoint_every=10**9,
        )
        resolve_profile(config, task)  # a bad --set is refused before any training
    except UserError as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep if args.keep is not None else Path(tmp) / "run"
        start = time.perf_counter()
        train(dataclasses.replace(config, out=out))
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
