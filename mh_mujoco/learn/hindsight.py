"""Hindsight transitions of MH-DDPG (the paper's Algorithm 1, extended as HER and HAC do).

The learner stores some transitions a second time, as if they had been made against other
targets, or with the command that produced what a level actually achieved:

- hindsight goals (`Profile.hindsight_goals`): the top level's episode relabelled with goals
  where its robots got (HER, Andrychowicz et al. 2017; HAC, Levy et al. 2019);
- hindsight subgoals (`Profile.hindsight_subgoals`): a lower level's segment relabelled with
  subgoals where each robot got;
- the hindsight action (`Profile.upper_transitions`): the command of an abstract level that
  would have moved its robots to where the level below got (HAC's hindsight action).

A relabelled row is what the env would have observed and paid with those targets: the env
computes observations and rewards (`HierarchyEnv.with_targets`, `HierarchyEnv.level_reward`);
this module decides what to relabel with what. `mhddpg.run_episode` calls it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from mh_mujoco.learn.buffer import ReplayBuffer
from mh_mujoco.sim.robots import action_from_command

if TYPE_CHECKING:
    from mh_mujoco.env import HierarchyEnv


def relabel_goals(
    env: HierarchyEnv,
    obs: np.ndarray,
    reward: np.ndarray,
    next_obs: np.ndarray,
    goals: np.ndarray,
    new_goals: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transitions of the top level as if its task goals had been `new_goals`.

    Args:
        env: the env that made them.
        obs, next_obs: (T, N, D) top-level observations of T transitions (any rows).
        reward: (T, N) their rewards.
        goals: (T, M, 2) the goals they were observed and rewarded against.
        new_goals: (T, M, 2) the goals to relabel them with.

    Returns:
        (obs, reward, next_obs) float32: the goal part of each observation (the goals'
        (distance, angle) pairs, in TaskSpec.goal_order) and the goal part of each reward
        (goal term and target bonus, with the "matched" term's matching at the step's start)
        recomputed from the positions in the observations; the rest (velocities, other
        robots, range readings, a flat task's contact penalty) is kept.
    """
    top = env.num_levels - 1
    start = np.asarray(obs[..., :2], np.float64)
    end = np.asarray(next_obs[..., :2], np.float64)
    # the abstract top level's reward is its goal part; a flat task's also has the contacts
    kept = (
        0.0
        if top > 0
        else np.asarray(reward, np.float64) - env.level_reward(top, start, end, goals)
    )
    new_reward = kept + env.level_reward(top, start, end, new_goals)
    new_obs = env.with_targets(top, obs, new_goals)
    new_next = env.with_targets(top, next_obs, new_goals)
    return new_obs, new_reward.astype(np.float32), new_next


def relabel_subgoals(
    env: HierarchyEnv,
    level: int,
    obs: np.ndarray,
    reward: np.ndarray,
    next_obs: np.ndarray,
    subgoals: np.ndarray,
    new_subgoals: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transitions of a level below the top as if its subgoals had been `new_subgoals` (HER at
    level 0; HAC's hindsight goal transitions of the lower levels).

    Args:
        env: the env that made them.
        level: a level k below the top.
        obs, next_obs: (T, N, D_k) observations of T transitions of level k (any rows).
        reward: (T, N) their rewards.
        subgoals: (T, N, 2) the subgoals they were observed and rewarded against (robot i's
            subgoal i).
        new_subgoals: (T, N, 2) the subgoals to relabel them with.

    Returns:
        (obs, reward, next_obs) float32: the subgoal part of each observation (every robot's
        pairs, own first, in TaskSpec.subgoal_view) and the subgoal part of each reward (goal
        term under RewardSpec.subgoal_distance and target bonus) recomputed from the positions
        in the observations; the rest (velocities, other robots, range readings, level 0's
        contact penalty) is kept.
    """
    if not 0 <= level < env.num_levels - 1:
        raise ValueError(f"level must be below the top, in [0, {env.num_levels - 2}], got {level}")
    start = np.asarray(obs[..., :2], np.float64)
    end = np.asarray(next_obs[..., :2], np.float64)
    subgoals = np.asarray(subgoals, np.float64)
    new_subgoals = np.asarray(new_subgoals, np.float64)
    kept = np.asarray(reward, np.float64) - env.level_reward(level, start, end, subgoals)
    new_reward = kept + env.level_reward(level, start, end, new_subgoals)
    new_obs = env.with_targets(level, obs, new_subgoals)
    new_next = env.with_targets(level, next_obs, new_subgoals)
    return new_obs, new_reward.astype(np.float32), new_next


def hindsight_action(
    env: HierarchyEnv, level: int, start: np.ndarray, end: np.ndarray
) -> np.ndarray:
    """(B, N, 5) float32: the command of level k > 0 that moves its kinematic robots from
    `start` to `end` (B, N, 2) in one free step, clipped to [-1, 1]^2, in the tanh head's
    encoding (HAC's hindsight action)."""
    if not 0 < level < env.num_levels:
        raise ValueError(
            f"level must be an abstract level in [1, {env.num_levels - 1}], got {level}"
        )
    u = (np.asarray(end) - np.asarray(start)) / env.abstract[level - 1].step_size
    return action_from_command(u).astype(np.float32)


def later_steps(rng: np.random.Generator, num_envs: int, count: int, *rest: int) -> np.ndarray:
    """HER's "future" draws: for each step t of (num_envs, count, *rest), a step drawn
    uniformly from t to count - 1."""
    first = np.arange(count).reshape((1, count) + (1,) * len(rest))
    return first + (rng.random((num_envs, count, *rest)) * (count - first)).astype(int)


def add_hindsight_goals(
    env: HierarchyEnv,
    buffer: ReplayBuffer,
    steps: Sequence[tuple],
    rng: np.random.Generator,
    strategy: str = "final",
) -> int:
    """Store the top level's transitions of an episode again, relabelled with goals where its
    robots got (`Profile.hindsight_goals`): "final", where they ended the episode; "future",
    for each step, where they were after a step drawn uniformly from that one to the last
    (one draw per env and step: the goals are one set, placed at once). Only rows whose new
    goals lie `min_goal_separation` apart, as the task's goals do, are kept; the new goals
    come in random order ("assigned": goal i where robot i got). `steps`: the episode's
    (obs, action, reward, next_obs) with (B, N, ...) parts, against the env's goals. Returns
    the rows added."""
    if env.num_goals != env.num_robots:
        raise ValueError(
            "hindsight goals need as many goals as robots, "
            f"got {env.num_goals} and {env.num_robots}"
        )
    obs, action, reward, next_obs = (np.stack(part, axis=1) for part in zip(*steps, strict=True))
    num_envs, count = obs.shape[:2]
    reached = next_obs[..., :2].astype(np.float64)  # (B, T, N, 2) where the top's robots got
    if strategy == "final":
        new_goals = np.repeat(reached[:, -1:], count, axis=1)
    elif strategy == "future":
        later = later_steps(rng, num_envs, count)  # one draw per env and step
        new_goals = np.take_along_axis(reached, later[..., None, None], axis=1)
    else:
        raise ValueError(f"hindsight goal strategy must be final or future, got {strategy!r}")
    apart = np.linalg.norm(new_goals[:, :, :, None] - new_goals[:, :, None], axis=-1)
    apart[..., np.arange(env.num_robots), np.arange(env.num_robots)] = np.inf
    keep = apart.min(axis=(2, 3)) >= env.task.min_goal_separation  # (B, T)
    if not keep.any():
        return 0
    new_goals = new_goals[keep]  # (rows, N, 2)
    if env.task.reward.goal_term != "assigned":
        # "final": one order per episode (all its rows alike), "future": one per row
        episodes = int(keep[:, 0].sum()) if strategy == "final" else len(new_goals)
        order = np.argsort(rng.random((episodes, env.num_robots)), axis=1)
        if strategy == "final":
            order = np.repeat(order, count, axis=0)  # rows are episode-major
        new_goals = np.take_along_axis(new_goals, order[..., None], axis=1)
    goals = np.repeat(env.goals[:, None], count, axis=1)[keep]  # (rows, M, 2)
    new_obs, new_reward, new_next = relabel_goals(
        env, obs[keep], reward[keep], next_obs[keep], goals, new_goals
    )
    buffer.add(new_obs, action[keep], new_reward, new_next)
    return int(keep.sum())


def add_hindsight_subgoals(
    env: HierarchyEnv,
    buffer: ReplayBuffer,
    level: int,
    steps: Sequence[tuple],
    strategy: str = "final",
    rng: np.random.Generator | None = None,
) -> int:
    """Store one segment of level k < top again with every robot's subgoal relabelled
    (`Profile.hindsight_subgoals`): "final", where that robot ended the segment; "future",
    for each step, where that robot was after a step drawn uniformly from this one to the
    segment's last (each robot its own draw, from `rng`). `steps`: the segment's
    (obs, action, reward, next_obs, subgoals) with (B, N, ...) parts. Returns the rows added
    (B x steps)."""
    obs, action, reward, next_obs, subgoals = (
        np.stack(part, axis=1) for part in zip(*steps, strict=True)
    )  # (B, T, ...)
    num_envs, count, num_robots = obs.shape[:3]
    reached = next_obs[..., :2].astype(np.float64)  # (B, T, N, 2) where the robots got
    if strategy == "final":
        new_subgoals = np.repeat(reached[:, -1:], count, axis=1)
    elif strategy == "future":
        if rng is None:
            raise ValueError('hindsight subgoals "future" needs an rng for the draws')
        later = later_steps(rng, num_envs, count, num_robots)  # one draw per robot
        new_subgoals = np.take_along_axis(reached, later[..., None], axis=1)
    else:
        raise ValueError(f"hindsight subgoal strategy must be final or future, got {strategy!r}")

    def rows(x: np.ndarray) -> np.ndarray:  # (B, T, ...) -> (B T, ...)
        return x.reshape((num_envs * count,) + x.shape[2:])

    new_obs, new_reward, new_next = relabel_subgoals(
        env, level, rows(obs), rows(reward), rows(next_obs), rows(subgoals), rows(new_subgoals)
    )
    buffer.add(new_obs, rows(action), new_reward, new_next)
    return num_envs * count
