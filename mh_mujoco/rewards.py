"""Reward, coverage and success terms (paper eqs. 21-25, as docs/MODEL.md defines them). Pure numpy.

Shapes: B environments, N robots, M goals; positions are planar (m).
"""

from __future__ import annotations

import itertools

import numpy as np

from mh_mujoco.task import RewardSpec


def goal_distances(positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(B, N, 2) robots, (B, M, 2) goals -> (B, N, M) centre distances."""
    return np.linalg.norm(positions[:, :, None, :] - goals[:, None, :, :], axis=-1)


def coverage_term(positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(B,) -sum_j min_i d(robot_i, goal_j): the shared top-level (MPE simple_spread) term."""
    return -goal_distances(positions, goals).min(axis=1).sum(axis=1)


def assigned_term(positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(B,) -sum_i d(robot_i, goal_i): the "assigned" variant's term (robot i owns goal i)."""
    return -np.linalg.norm(positions - goals, axis=-1).sum(axis=1)


def matching(
    positions: np.ndarray, goals: np.ndarray, distances: np.ndarray | None = None
) -> np.ndarray:
    """(B, N) int: the goal of each robot under the assignment of robots to goals with the least
    total distance (N == M; the minimum over all N! permutations, batched over B, so meant
    for small N: 3 robots are 6 permutations). `distances`: the (B, N, M) robot-goal distances
    to use (default: the straight-line ones; the "geodesic" goal distance passes its own)."""
    num = positions.shape[1]
    perms = _permutations(num)  # (P, N)
    if distances is None:
        distances = goal_distances(positions, goals)  # (B, N, M)
    costs = distances[:, np.arange(num)[None, :], perms].sum(axis=-1)  # (B, P)
    return perms[costs.argmin(axis=1)]


def _permutations(num: int) -> np.ndarray:
    if num not in _PERMUTATIONS:
        _PERMUTATIONS[num] = np.array(list(itertools.permutations(range(num))), dtype=np.int64)
    return _PERMUTATIONS[num]


_PERMUTATIONS: dict[int, np.ndarray] = {}


def own_goal_distances(
    positions: np.ndarray,
    goals: np.ndarray,
    spec: RewardSpec,
    match: np.ndarray | None = None,
    distances: np.ndarray | None = None,
) -> np.ndarray:
    """(B, N) d(robot_i, its own goal): goal i ("assigned") or its matched goal ("matched":
    `match` (B, N), by default the matching of `positions` themselves). `distances`: (B, N, M)
    robot-goal distances to read them from (default: straight lines)."""
    if spec.goal_term == "assigned":
        own_index = np.broadcast_to(np.arange(positions.shape[1]), positions.shape[:2])
    elif spec.goal_term == "matched":
        own_index = matching(positions, goals, distances) if match is None else match
    else:
        raise ValueError(f"goal_term {spec.goal_term!r} gives no robot an own goal")
    if distances is None:
        own = np.take_along_axis(goals, own_index[..., None], axis=1)
        return np.linalg.norm(positions - own, axis=-1)
    return np.take_along_axis(distances, own_index[..., None], axis=2)[..., 0]


def task_goal_term(positions: np.ndarray, goals: np.ndarray, spec: RewardSpec) -> np.ndarray:
    """(B,) the goal term of the task's reported return: "assigned" for that variant, else the
    coverage term (the "matched" learning signal is scored like the paper's task)."""
    if spec.goal_term == "assigned":
        return assigned_term(positions, goals)
    return coverage_term(positions, goals)


def top_goal_reward(
    positions: np.ndarray,
    goals: np.ndarray,
    spec: RewardSpec,
    match: np.ndarray | None = None,
    distances: np.ndarray | None = None,
) -> np.ndarray:
    """(B, N) the goal term each robot of the top level learns from (RewardSpec.goal_term and
    .credit): shared, the level's sum (coverage, assigned or matched) for every robot;
    per-robot, -d(robot_i, own goal) ("coverage" has no owner per goal and stays shared).
    `match`: the matching that "matched" pairs robots with goals by (see `own_goal_distances`);
    `distances`: the (B, N, M) robot-goal distances d (default: straight lines)."""
    num = positions.shape[1]
    if spec.credit == "per_robot" and spec.goal_term != "coverage":
        return -own_goal_distances(positions, goals, spec, match, distances)
    if spec.goal_term == "coverage":
        if distances is None:
            distances = goal_distances(positions, goals)
        term = -distances.min(axis=1).sum(axis=1)
    else:
        term = -own_goal_distances(positions, goals, spec, match, distances).sum(axis=1)
    return np.repeat(term[:, None], num, axis=1)


def lower_goal_reward(
    positions: np.ndarray,
    subgoals: np.ndarray,
    spec: RewardSpec,
    distances: np.ndarray | None = None,
) -> np.ndarray:
    """(B, N) the goal term each robot of a lower level learns from: shared, the level's
    -sum_i d(robot_i, subgoal_i); per-robot, -d(robot_i, subgoal_i). `distances`: the (B, N)
    robot-own-subgoal distances to use (default: straight lines; the "geodesic" subgoal
    distance passes its own)."""
    if distances is None:
        distances = np.linalg.norm(positions - subgoals, axis=-1)
    if spec.credit == "per_robot":
        return -distances
    return np.repeat(-distances.sum(axis=1, keepdims=True), positions.shape[1], axis=1)


def target_bonus(
    positions: np.ndarray,
    targets: np.ndarray,
    radius: float,
    spec: RewardSpec,
    top: bool,
    match: np.ndarray | None = None,
) -> np.ndarray:
    """(B, N) the target bonus for each robot within `radius` of its own target: its subgoal
    below the top (`targets` the (B, N, 2) subgoals; spec.subgoal_bonus unless None); at the
    top (`targets` the goals) its assigned or matched goal, or with "coverage" its nearest
    goal (spec.target_bonus)."""
    if not top:
        own = np.linalg.norm(positions - targets, axis=-1)
    elif spec.goal_term == "coverage":
        own = goal_distances(positions, targets).min(axis=2)
    else:
        own = own_goal_distances(positions, targets, spec, match)
    return level_bonus(spec, top) * (own <= radius)


def team_shared(reward: np.ndarray, share: float) -> np.ndarray:
    """(B, N) (1 - share) * reward + share * the mean over the N robots
    (RewardSpec.subgoal_team_share)."""
    return (1.0 - share) * reward + share * reward.mean(axis=1, keepdims=True)


def level_bonus(spec: RewardSpec, top: bool) -> float:
    """The target bonus a level pays: spec.target_bonus at the top, spec.subgoal_bonus below
    it unless that is None."""
    if top or spec.subgoal_bonus is None:
        return spec.target_bonus
    return spec.subgoal_bonus


def subgoal_term(positions: np.ndarray, subgoals: np.ndarray) -> np.ndarray:
    """(B,) -sum_i d(robot_i, subgoal_i): the shared term of a lower level."""
    return -np.linalg.norm(positions - subgoals, axis=-1).sum(axis=1)


def contact_penalty(
    robot_contacts: np.ndarray, obstacle_contacts: np.ndarray, spec: RewardSpec
) -> np.ndarray:
    """(B, N) level-0 penalty: spec.robot_collision per touched robot, spec.obstacle_hit when
    touching an obstacle."""
    return spec.robot_collision * robot_contacts + spec.obstacle_hit * obstacle_contacts


def covered_goals(positions: np.ndarray, goals: np.ndarray, radius: float) -> np.ndarray:
    """(B, M) bool: some robot's centre is within `radius` of goal j."""
    return goal_distances(positions, goals).min(axis=1) <= radius
