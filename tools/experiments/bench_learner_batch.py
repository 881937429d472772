"""The batched MADDPG update against the per-agent Python loop at other minibatch sizes than
`mh-mujoco bench`'s 1024 (`mh_mujoco.learn.bench.update_rates`, one torch thread, the timings
interleaved in chunks, median of each).

    python tools/experiments/bench_learner_batch.py [--batch 1 --batch 1024] [--seconds 4.5]

At a small minibatch the update is bound by per-call overhead, which batching the agents
removes; at 1024 it is bound by arithmetic, which batching does not reduce.
"""

from __future__ import annotations

import argparse
import json

import torch

import mh_mujoco.learn.bench as learn_bench


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, action="append", help="minibatch (repeatable)")
    parser.add_argument("--seconds", type=float, default=4.5, help="timing per minibatch size")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for batch in args.batch or [1, 1024]:
        learn_bench.BATCH = batch  # `update_rates` draws its random minibatch of this size
        batched, naive = learn_bench.update_rates(seconds=args.seconds)
        rows.append(
            {
                "minibatch": batch,
                "learner_updates_per_s": batched,
                "naive_learner_updates_per_s": naive,
                "learner_speedup": batched / naive,
            }
        )
    print(
        json.dumps({"torch_threads": 1, "agents": learn_bench.NUM_AGENTS, "rows": rows}, indent=2)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
