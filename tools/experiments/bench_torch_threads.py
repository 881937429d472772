"""Why training runs torch on one thread: MH-DDPG training speed (spread_mid, B = 64, `paper`
profile, collection and updates on one learner thread: `mh_mujoco.learn.bench.train_rate`) and the batched MADDPG
update alone (minibatch 1024), with torch on 1 thread against more, in alternating rounds
(MuJoCo's batch keeps its own threads, one per CPU, in both).

    python tools/experiments/bench_torch_threads.py [--threads 1 --threads 2] [--rounds 2] [--train-rounds 2]

Prints each figure's best over the rounds and its ratio to the 1-thread figure.
"""

from __future__ import annotations

import argparse
import json
import os

import torch

from mh_mujoco.learn.bench import train_rate, update_rates


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, action="append", help="torch threads (repeatable)")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds")
    parser.add_argument("--train-rounds", type=int, default=2, help="play_rounds timed per round")
    args = parser.parse_args()
    counts = args.threads or [1, 2]
    train = {n: 0.0 for n in counts}
    update = {n: 0.0 for n in counts}
    for _ in range(args.rounds):
        for n in counts:
            torch.set_num_threads(n)
            train[n] = max(
                train[n], train_rate(rounds=args.train_rounds, warmup_rounds=4, learner_threads=1)
            )
            update[n] = max(update[n], update_rates(seconds=1.5, chunks=1)[0])
    base = counts[0]
    print(
        json.dumps(
            {
                "cpus": os.cpu_count(),
                "train_env_steps_per_s": train,
                "learner_updates_per_s": update,
                "train_slowdown_vs_first": {n: train[base] / train[n] for n in counts},
                "update_slowdown_vs_first": {n: update[base] / update[n] for n in counts},
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
