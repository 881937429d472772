"""Memory over long runs: resident set size (VmRSS of /proc/self/status) sampled every
`--every` episodes over `--episodes` episodes of

- `env`: the env alone (random actions in [0, 1], every level acting, B envs), and
- `train`: training (the trainer's `Run`: env, learner, K replay buffers, exploration noise,
  minibatch sampling and updates, exactly the rounds `mh-mujoco train` plays).

A replay buffer legitimately grows until it is full (its arrays come from `np.zeros`, backed
lazily by the OS), so the training figures are also given as RSS minus the bytes of the buffers'
filled rows, and the buffers are small (`--buffer-capacity`, 100k rows per level by default) so
that most of them fill early. A leak shows as `rss_minus_buffers_mb` rising after warm-up.

    .venv/bin/python tools/experiments/bench_memory.py            # spread_mid, mhddpg, B=64, 10,000 episodes

Prints one JSON object (figures with units in the key names).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import mh_mujoco  # noqa: E402  (sets MUJOCO_GL before mujoco is imported)

MB = 1024 * 1024


def rss_bytes() -> int:
    """VmRSS of this process, in bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def _summary(episodes: list[int], values_mb: list[float], warmup: int) -> dict:
    """Growth after the first sample at or past `warmup` episodes, and a fitted slope."""
    after = [(e, v) for e, v in zip(episodes, values_mb, strict=True) if e >= warmup]
    if len(after) < 2:
        return {}
    e, v = np.array(after, dtype=np.float64).T
    slope = float(np.polyfit(e, v, 1)[0]) * 1000
    return {
        "warmup_episodes": int(e[0]),
        "growth_after_warmup_mb": round(float(v[-1] - v[0]), 2),
        "max_minus_min_after_warmup_mb": round(float(v.max() - v.min()), 2),
        "slope_after_warmup_mb_per_1000_episodes": round(slope, 3),
    }


def bench_env(task: str, episodes: int, every: int, num_envs: int, warmup: int, seed: int) -> dict:
    env = mh_mujoco.make_env(task, num_envs=num_envs, seed=seed)
    rng = np.random.default_rng(seed)
    samples: list[tuple[int, float]] = [(0, rss_bytes() / MB)]
    done, rounds, start = 0, 0, time.perf_counter()
    next_sample = every
    while done < episodes:
        env.reset(seed=seed + rounds)
        while True:
            step = env.step(rng.uniform(size=(num_envs, env.num_robots, 5)))
            if step.episode_end:
                break
        rounds += 1
        done += num_envs
        if done >= next_sample:
            samples.append((done, rss_bytes() / MB))
            next_sample += every
    episodes_at, rss = (list(x) for x in zip(*samples, strict=True))
    return {
        "episodes": done,
        "wall_s": round(time.perf_counter() - start, 1),
        "sample_episodes": episodes_at,
        "rss_mb": [round(x, 1) for x in rss],
        **_summary(episodes_at, rss, warmup),
    }


def bench_train(
    task: str,
    algo: str,
    episodes: int,
    every: int,
    num_envs: int,
    capacity: int,
    warmup: int,
    seed: int,
) -> dict:
    import torch

    from mh_mujoco.learn.buffer import buffer_bytes
    from mh_mujoco.learn.run import Run
    from mh_mujoco.learn.trainer import TrainConfig, resolve_profile
    from mh_mujoco.task import load_task

    torch.set_num_threads(1)  # as the trainer
    config = TrainConfig(task=task, algo=algo, buffer_capacity=capacity, progress=False)
    profile, spec = resolve_profile(config, load_task(task))
    run = Run(spec, algo, profile, seed, num_envs)

    def filled_bytes() -> int:
        return sum(
            buffer_bytes(len(b), b.num_agents, b.obs_dim, b.action_dim)
            for b in run.learning.buffers
        )

    rows: list[tuple[int, float, float]] = [(0, rss_bytes() / MB, 0.0)]
    start = time.perf_counter()
    next_sample = every
    while run.episodes < episodes:
        run.play_round()
        run.episodes += num_envs
        if run.episodes >= next_sample:
            rows.append((run.episodes, rss_bytes() / MB, filled_bytes() / MB))
            next_sample += every
    episodes_at, rss, filled = (list(x) for x in zip(*rows, strict=True))
    net = [r - f for r, f in zip(rss, filled, strict=True)]
    full = [
        buffer_bytes(b.capacity, b.num_agents, b.obs_dim, b.action_dim) / MB
        for b in run.learning.buffers
    ]
    return {
        "episodes": run.episodes,
        "wall_s": round(time.perf_counter() - start, 1),
        "buffer_capacity_rows": capacity,
        "buffer_full_mb": [round(x, 1) for x in full],
        "buffer_rows_at_end": [len(b) for b in run.learning.buffers],
        "updates_at_end": list(run.learning.updates),
        "sample_episodes": episodes_at,
        "rss_mb": [round(x, 1) for x in rss],
        "buffers_filled_mb": [round(x, 1) for x in filled],
        "rss_minus_buffers_mb": [round(x, 1) for x in net],
        **_summary(episodes_at, net, warmup),
        "rss_only": _summary(episodes_at, rss, warmup),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="spread_mid")
    parser.add_argument("--algo", default="mhddpg")
    parser.add_argument("--episodes", type=int, default=10_000)
    parser.add_argument("--every", type=int, default=500, help="sample every this many episodes")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--buffer-capacity", type=int, default=100_000, help="rows per level")
    parser.add_argument(
        "--warmup", type=int, default=2000, help="growth is measured from this episode on"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", choices=("env", "train"), help="run one of the two parts")
    args = parser.parse_args(argv)
    result: dict = {
        "task": args.task,
        "algo": args.algo,
        "num_envs": args.num_envs,
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    if args.only in (None, "env"):
        result["env_only"] = bench_env(
            args.task, args.episodes, args.every, args.num_envs, args.warmup, args.seed
        )
    if args.only in (None, "train"):
        result["train"] = bench_train(
            args.task,
            args.algo,
            args.episodes,
            args.every,
            args.num_envs,
            args.buffer_capacity,
            args.warmup,
            args.seed,
        )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
