"""Where a training run's time goes: env stepping, acting, storing, minibatch sampling, the
learner's input features, the update rounds of each level, and the rest of the loop (Python),
for `Run.play_round` (`mh_mujoco.learn.trainer`) after a warm-up that fills the buffers past
`learning_starts`.

    python tools/profile_training.py [--task spread_mid] [--algo mhddpg] [--profile paper]
                                     [--envs 64] [--warmup-rounds 4] [--rounds 3]
                                     [--learner-threads 1] [--ops] [--set FIELD=VALUE ...]
                                     [--seeds S]

Each part is timed by wrapping the functions the loop calls (`env.step`, `learner.act` with
its input features, `ReplayBuffer.add`/`sample_indices`/`rows`, `mhddpg.network_batch` (the
minibatches' input features), `maddpg.update_group` per level, `HierarchicalLearner.settle`);
"other" is the round's wall time minus the main thread's parts. `--seeds S` profiles S seeds
batched (`train --seeds`, `run.SeedRuns`): the update rounds are then `maddpg.update_seeds`. With `--learner-threads 2` the
upper levels' update rounds run on the helper thread beside the main thread's parts, and
"waiting for the helper" is the main thread's idle time where it needs their result. `--ops`
adds a `torch.profiler` table of the top level's update rounds (operators by their own CPU
time).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import defaultdict

import torch

import mh_mujoco.learn.mhddpg as mhddpg
from mh_mujoco.learn.buffer import ReplayBuffer
from mh_mujoco.learn.overrides import apply_overrides, parse_overrides
from mh_mujoco.learn.profiles import PROFILES
from mh_mujoco.learn.run import Run, SeedRuns
from mh_mujoco.task import load_task


def _timed(totals: dict, counts: dict, key, function):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            totals[key(*args) if callable(key) else key] += time.perf_counter() - start
            counts[key(*args) if callable(key) else key] += 1

    return wrapper


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="spread_mid")
    parser.add_argument("--algo", default="mhddpg")
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--warmup-rounds", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=3, help="rounds of B episodes timed")
    parser.add_argument("--learner-threads", type=int, default=1, help="1, or 2 (a helper)")
    parser.add_argument("--ops", action="store_true", help="also a torch.profiler table")
    parser.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE", help="as train's --set"
    )
    parser.add_argument("--seeds", type=int, default=1, help="S seeds batched (train --seeds)")
    args = parser.parse_args()
    torch.set_num_threads(1)  # as the trainer (TrainConfig.num_threads)
    changes = parse_overrides(args.set)
    profile, task = apply_overrides(PROFILES[args.profile], load_task(args.task), changes)
    if args.seeds > 1:
        lone = [Run(task, args.algo, profile, s, args.envs, 1) for s in range(args.seeds)]
        run = SeedRuns(lone, args.learner_threads)
        envs, learning = [r.env for r in lone], lone[0].learning
    else:
        run = Run(task, args.algo, profile, 0, args.envs, args.learner_threads)
        envs, learning = [run.env], run.learning
    for _ in range(args.warmup_rounds):
        run.play_round()

    totals: dict = defaultdict(float)
    counts: dict = defaultdict(int)
    for env in envs:
        env.step = _timed(totals, counts, "env.step", env.step)
    run.learner.act = _timed(totals, counts, "learner.act", run.learner.act)
    run.learner.settle = _timed(totals, counts, "waiting for the helper", run.learner.settle)
    network_batch = mhddpg.network_batch  # the minibatches' input features (main thread)
    mhddpg.network_batch = _timed(totals, counts, "minibatch input features", network_batch)
    add, indices, rows_of = ReplayBuffer.add, ReplayBuffer.sample_indices, ReplayBuffer.rows
    ReplayBuffer.add = _timed(totals, counts, "buffer.add", add)
    ReplayBuffer.sample_indices = _timed(totals, counts, "buffer.sample_indices", indices)
    ReplayBuffer.rows = _timed(totals, counts, "buffer.rows (gather)", rows_of)
    level_of = {id(group): k for k, group in enumerate(run.learner.groups)}
    update = mhddpg._update  # called by the rounds, on the helper thread too
    mhddpg._update = _timed(
        totals, counts, lambda g, *_: f"update rounds, level {level_of[id(g)]}", update
    )
    steps_before, start = learning.env_steps, time.perf_counter()
    for _ in range(args.rounds):
        run.play_round()
    wall = time.perf_counter() - start
    ReplayBuffer.add, ReplayBuffer.sample_indices, ReplayBuffer.rows = add, indices, rows_of
    mhddpg._update, mhddpg.network_batch = update, network_batch

    env_steps = (learning.env_steps - steps_before) * args.seeds
    # with a helper (learner_threads 2) the upper levels' rounds run beside this thread, whose
    # own time is its other parts plus its waits for the helper
    beside = {f"update rounds, level {k}" for k in range(1, run.learner.num_levels)}
    if args.learner_threads == 1:
        beside = set()
    other = wall - sum(v for k, v in totals.items() if k not in beside)
    rows = {k: {"s": v, "share": v / wall, "calls": counts[k]} for k, v in sorted(totals.items())}
    rows["other (loop, Python)"] = {"s": other, "share": other / wall, "calls": 0}
    print(
        json.dumps(
            {
                "task": args.task,
                "algo": args.algo,
                "profile": profile.name,
                "sets": args.set,
                "seeds": args.seeds,
                "learner_threads": args.learner_threads,
                "num_envs": args.envs,
                "rounds": args.rounds,
                "wall_s": wall,
                "train_env_steps_per_s": env_steps / wall,  # summed over the seeds
                "load_average": os.getloadavg(),
                "parts": rows,
            },
            indent=2,
        )
    )
    if args.ops and args.seeds == 1:
        _ops_table(run)
    return 0


def _ops_table(run: Run) -> None:
    from torch.profiler import ProfilerActivity, profile

    level = run.learner.num_levels - 1
    group, buffer = run.learner.groups[level], run.learning.buffers[level]
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(20):
            batch = buffer.sample(group.profile.batch_size, run.sample_rng)
            mhddpg.update_round(run.learner, level, batch, None)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))


if __name__ == "__main__":
    raise SystemExit(main())
