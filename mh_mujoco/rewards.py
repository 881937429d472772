"""Reward, coverage and success terms (paper eqs. 21-25, as docs/MODEL.md defines them). Pure numpy.

Shapes: B environments, N robots, M goals; positions are planar (m).
"""

from __future__ import annotations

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


def task_goal_term(positions: np.ndarray, goals: np.ndarray, spec: RewardSpec) -> np.ndarray:
    """(B,) the task's goal term of RewardSpec.goal_term ("coverage" or "assigned")."""
    if spec.goal_term == "assigned":
        return assigned_term(positions, goals)
    return coverage_term(positions, goals)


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
