"""Where the env's step time goes: a cProfile of the flat env's `step` with random actions, and
the share of it spent inside `mujoco.batch`'s C calls (the physics, collision and sensors of
every substep) against everything else (controls, observations, rewards, book-keeping in
Python and NumPy).

    python tools/profile_env.py [--task spread_mid] [--envs 64] [--steps 800] [--top 12]

cProfile adds its own cost to every Python call, so the Python share it shows is an upper
bound; `mh-mujoco bench` (real_over_raw) measures the same split without a profiler.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats

import numpy as np

import mh_mujoco


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="spread_mid")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--top", type=int, default=12, help="rows of the profile to print")
    args = parser.parse_args()
    env = mh_mujoco.make_env(args.task, num_envs=args.envs, seed=0, flat=True)
    rng = np.random.default_rng(0)
    actions = rng.uniform(size=(64, args.envs, env.num_robots, env.action_dim))

    def run(count: int) -> None:
        env.reset(seed=0)
        for t in range(count):
            if env.step(actions[t % 64]).episode_end:
                env.reset()

    run(20)  # warm up
    profiler = cProfile.Profile()
    profiler.enable()
    run(args.steps)
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    batch_calls = {
        func: row[2]  # tottime: the time inside the C call itself
        for func, row in stats.stats.items()
        if "mujoco._batch" in func[2]  # rollout, step, forward, reset of mujoco.batch.Batch
    }
    inside = sum(batch_calls.values())
    print(f"{args.task}, B = {args.envs}, {args.steps} env steps: {total:.2f} s profiled")
    for func, seconds in sorted(batch_calls.items(), key=lambda kv: -kv[1]):
        print(f"  {func[2]:60s} {seconds:7.3f} s  {100 * seconds / total:5.1f} %")
    print(f"inside mujoco.batch's C calls: {100 * inside / total:.1f} % of the time")
    print(f"everything else (Python, NumPy): {100 * (total - inside) / total:.1f} %\n")
    stats.sort_stats("tottime").print_stats(args.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
