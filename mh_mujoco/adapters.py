"""What the library adapters (`pettingzoo.py`, `torchrl.py`) read off a flat HierarchyEnv:
the flat task of a given episode length, observation bounds, the global state and the goal
figures (success, coverage, worst-goal distance) of every environment at the current step.

Both adapters expose a task's real level run flat (`TaskSpec.flat()`: T real steps against the
task goals, the setting of DDPG and MADDPG). Neither imports the other's library.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mh_mujoco import rewards
from mh_mujoco.env import HierarchyEnv
from mh_mujoco.task import LevelSpec, TaskSpec, load_task

if TYPE_CHECKING:
    from mh_mujoco.sim.render import SceneRenderer

FAULT_SLACK = 1.0
"""m: how far beyond the arena bounds a real robot's centre may be before the env counts a
physics fault and re-spawns it (the bound the observation spaces state)."""


def flat_task(task: str | Path | TaskSpec, max_cycles: int | None = None) -> TaskSpec:
    """The flat task of `task` (one level, the real robots against the task goals), with an
    episode of `max_cycles` real steps (None: the task's own T).

    Raises:
        TaskError: unknown task (the message lists the known ones).
        ValueError: max_cycles not an integer >= 1.
    """
    spec = load_task(task).flat()
    if max_cycles is None:
        return spec
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1:
        raise ValueError(f"max_cycles must be an integer >= 1 or None, got {max_cycles!r}")
    level = LevelSpec(sensitivity=spec.levels[0].sensitivity, horizon=max_cycles)
    return dataclasses.replace(spec, levels=(level,))


def resolve_seed(seed: int | None) -> int:
    """`seed`, or with None a fresh one from the OS's entropy (so the env's seed is known)."""
    if seed is None:
        return int(np.random.SeedSequence().generate_state(1)[0])
    return seed


def observation_bounds(env: HierarchyEnv) -> tuple[np.ndarray, np.ndarray]:
    """(D,) float32 low and high of the real level's observation (`HierarchyEnv.obs_bounds`):
    positions within the arena bounds give or take the fault slack, velocities unbounded,
    distances and angles bounded, range readings in [0, 1]."""
    return env.obs_bounds(0)


def state_size(env: HierarchyEnv) -> int:
    """S = 4 N + 2 M, the global state's size."""
    return 4 * env.num_robots + 2 * env.num_goals


def state_bounds(env: HierarchyEnv) -> tuple[np.ndarray, np.ndarray]:
    """(S,) float32 low and high of `global_state`: robot positions as in the observation,
    velocities unbounded, goals within the arena bounds."""
    low, high = env.arena.bounds
    robot_low = np.concatenate([low - FAULT_SLACK, [-np.inf, -np.inf]])
    robot_high = np.concatenate([high + FAULT_SLACK, [np.inf, np.inf]])
    lows = [np.tile(robot_low, env.num_robots), np.tile(low, env.num_goals)]
    highs = [np.tile(robot_high, env.num_robots), np.tile(high, env.num_goals)]
    return np.concatenate(lows).astype(np.float32), np.concatenate(highs).astype(np.float32)


def global_state(env: HierarchyEnv) -> np.ndarray:
    """(B, S) float32: every robot's [x, y, vx, vy] (robot 0 first), then every goal's [x, y]."""
    positions, velocities = env.level_state(0)
    robots = np.concatenate([positions, velocities], axis=-1).reshape(env.num_envs, -1)
    goals = env.goals.reshape(env.num_envs, -1)
    return np.concatenate([robots, goals], axis=-1).astype(np.float32)


GOAL_FIGURES = ("success", "coverage", "worst_goal_distance")
"""The per-env figures `goal_figures` returns; at an episode's last step they are the episode's
(docs/MODEL.md: success is judged at the last real step)."""


def goal_figures(env: HierarchyEnv) -> dict[str, np.ndarray]:
    """(B,) float64 figures of the real robots now: success (every goal has a robot centre
    within the success radius), coverage (the fraction of goals that do) and the worst-goal
    distance `max_j min_i d(robot_i, goal_j)` (m)."""
    positions = env.real.positions()
    covered = rewards.covered_goals(positions, env.goals, env.task.success_radius)
    worst = rewards.goal_distances(positions, env.goals).min(axis=1).max(axis=1)
    return {
        "success": covered.all(axis=1).astype(np.float64),
        "coverage": covered.mean(axis=1).astype(np.float64),
        "worst_goal_distance": worst.astype(np.float64),
    }


def scene_renderer(env: HierarchyEnv, width: int, height: int) -> SceneRenderer:
    """A SceneRenderer of `env`'s scene that frames the arena bounds (call close() when done)."""
    import mujoco

    from mh_mujoco.sim.render import SceneRenderer

    scene = env.scene  # a fresh model: the renderer resizes its offscreen buffer
    model = mujoco.MjModel.from_xml_string(scene.xml, dict(scene.assets))
    return SceneRenderer(
        model, env.arena.bounds, width=width, height=height, robot_radius=scene.robot.radius
    )
