"""Training speed over the env's speed, measured side by side in one process: the flat env's
`real_env_steps_per_s` (`mh_mujoco.bench.bench_real_env`, B = 64) before, between and after
the training runs, and real env steps per second of training (`Run.play_round`, collection and
updates) for each learner-thread count, in alternating passes.

    python tools/experiments/bench_training.py [--algo mhddpg] [--profile paper] [--threads 2 --threads 1]
                                   [--passes 2] [--rounds 2] [--warmup-rounds 4]

Prints, per thread count, env steps/s and its ratio to the mean env figure (`train_over_env`).
With `--threads 1` alone it also runs on code from before `learner_threads` existed (a worktree
of an older commit, its root first on PYTHONPATH), which is how docs/BENCHMARKS.md compares old
and new code.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import torch

from mh_mujoco.bench import bench_real_env
from mh_mujoco.learn.profiles import PROFILES
from mh_mujoco.learn.run import Run
from mh_mujoco.task import load_task


def _rate(args, threads: int) -> float:
    extra = (threads,) if threads != 1 else ()  # older Run signatures take no thread count
    run = Run(load_task(args.task), args.algo, PROFILES[args.profile], 0, 64, *extra)
    try:
        for _ in range(args.warmup_rounds):
            run.play_round()
        before, start = run.learning.env_steps, time.perf_counter()
        for _ in range(args.rounds):
            run.play_round()
        return (run.learning.env_steps - before) / (time.perf_counter() - start)
    finally:
        if hasattr(run.learner, "close"):
            run.learner.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="spread_mid")
    parser.add_argument("--algo", default="mhddpg")
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--threads", type=int, action="append", help="learner threads (1, 2)")
    parser.add_argument("--passes", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=2, help="timed rounds of 64 episodes")
    parser.add_argument("--warmup-rounds", type=int, default=4)
    args = parser.parse_args()
    torch.set_num_threads(1)  # as the trainer
    threads = args.threads or [2, 1]
    load_before = os.getloadavg()
    env: list[float] = []
    train: dict[int, list[float]] = {n: [] for n in threads}
    for _ in range(args.passes):
        env.append(bench_real_env(64, 400, 3, 0)[0])
        for n in threads:
            train[n].append(_rate(args, n))
    env.append(bench_real_env(64, 400, 3, 0)[0])
    env_mean = float(np.mean(env))
    result = {
        "task": args.task,
        "algo": args.algo,
        "profile": args.profile,
        "real_env_steps_per_s": env,
        "train_env_steps_per_s": {n: train[n] for n in threads},
        "train_over_env": {n: float(np.mean(train[n])) / env_mean for n in threads},
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
