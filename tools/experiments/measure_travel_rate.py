"""Measure how fast the heuristic's robots really travel (the constant of mh_mujoco/sim/reach.py).

Runs the scripted heuristic on an arena with a long episode and, for every robot that reaches
its assigned goal, divides the geodesic spawn-to-goal path (free-space grid, 0.12 m clearance)
by the time it took, acceleration, turns and the final approach included. Prints the
distance-weighted mean rate in m/s and as a fraction of the top speed, and, with --horizons,
the heuristic's success at each episode length (the flat task, one level of that many steps).

    MUJOCO_GL=egl python tools/experiments/measure_travel_rate.py tests/data/arenas/two_gates.xml \\
        --robot point_mass --episodes 128 --horizons 40,60,80
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

import mh_mujoco  # noqa: E402
from mh_mujoco.evaluate import run_episodes  # noqa: E402
from mh_mujoco.policies import HeuristicPolicy  # noqa: E402
from mh_mujoco.sim.arena import SPAWN_CLEARANCE  # noqa: E402
from mh_mujoco.sim.grid import free_space_grid, geodesic_distance  # noqa: E402
from mh_mujoco.task import PAPER_LEVELS, LevelSpec, TaskSpec  # noqa: E402


def flat_task(arena: str, robot: str, steps: int) -> TaskSpec:
    """The paper's spread task in `arena`, as one level of `steps` real steps."""
    mu0 = PAPER_LEVELS[0].sensitivity
    return TaskSpec(
        name="travel_rate",
        arena=arena,
        robot=robot,
        levels=(LevelSpec(sensitivity=mu0, horizon=steps),),
    )


def measure(arena: str, robot: str, episodes: int, steps: int, seed: int) -> tuple[float, float]:
    """(rate m/s, top speed m/s): path length over travel time of the robots that arrive."""
    env = mh_mujoco.make_env(
        flat_task(arena, robot, steps), num_envs=episodes, seed=seed, flat=True
    )
    policy = HeuristicPolicy(env)
    grid = free_space_grid(env.arena, SPAWN_CLEARANCE)
    env.reset(seed=seed)
    policy.reset(env)
    start = env.real.positions().copy()
    arrival = np.full(start.shape[:2], -1)
    for step_index in range(1, steps + 1):
        step = env.step(policy.act(env))
        goals = env.goals[np.arange(episodes)[:, None], np.maximum(policy.assignment, 0)]
        near = np.linalg.norm(env.real.positions() - goals, axis=-1) <= env.task.success_radius
        arrival[(arrival < 0) & near & (policy.assignment >= 0)] = step_index
        if step.episode_end:
            break
    paths, times = [], []
    for b, i in np.argwhere(arrival > 0):
        source = np.zeros_like(grid.free)
        source[tuple(grid.cell_of(env.goals[b, policy.assignment[b, i]]))] = True
        length = geodesic_distance(grid, source)[tuple(grid.cell_of(start[b, i]))]
        if np.isfinite(length):
            paths.append(length)
            times.append(arrival[b, i] * env.task.control_dt)
    arrived = len(paths) / arrival.size
    print(f"{len(paths)} of {arrival.size} robots arrived ({arrived:.0%}) within {steps} steps")
    top = env.scene.robot.top_speed(env.task.levels[0].sensitivity)
    return float(np.sum(paths) / np.sum(times)), top


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arena", help="arena name or .xml path")
    parser.add_argument("--robot", default="point_mass", choices=("point_mass", "diff_drive"))
    parser.add_argument("--episodes", type=int, default=128)
    parser.add_argument("--steps", type=int, default=200, help="episode length of the measurement")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--horizons", default="", help="comma-separated episode lengths to score")
    args = parser.parse_args()
    rate, top = measure(args.arena, args.robot, args.episodes, args.steps, args.seed)
    print(f"travel rate {rate:.3f} m/s = {rate / top:.3f} of the top speed {top:g} m/s")
    for horizon in [int(h) for h in args.horizons.split(",") if h]:
        env = mh_mujoco.make_env(
            flat_task(args.arena, args.robot, horizon),
            num_envs=args.episodes,
            seed=args.seed,
            flat=True,
        )
        success = run_episodes(env, HeuristicPolicy(env), args.episodes, args.seed)["success"]
        print(f"heuristic success at {horizon} steps: {success.mean():.2f}")


if __name__ == "__main__":
    main()
