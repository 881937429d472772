"""Reward, coverage and success terms against hand-computed cases."""

import numpy as np

from mh_mujoco import rewards
from mh_mujoco.task import RewardSpec


def test_coverage_term_is_minus_sum_over_goals_of_nearest_robot():
    robots = np.array([[[0.0, 0.0], [3.0, 0.0]]])
    goals = np.array([[[0.0, 1.0], [3.0, 4.0], [1.0, 0.0]]])
    # goal 0: nearest robot 0 at 1; goal 1: robot 1 at 4; goal 2: robot 0 at 1
    np.testing.assert_allclose(rewards.coverage_term(robots, goals), [-6.0])


def test_subgoal_term_pairs_each_robot_with_its_own_subgoal():
    robots = np.array([[[0.0, 0.0], [1.0, 1.0]]])
    subgoals = np.array([[[3.0, 4.0], [1.0, 1.0]]])
    np.testing.assert_allclose(rewards.subgoal_term(robots, subgoals), [-5.0])


def test_contact_penalty_per_robot():
    spec = RewardSpec()
    robot_contacts = np.array([[2, 1, 1]])
    obstacle = np.array([[False, True, False]])
    np.testing.assert_allclose(
        rewards.contact_penalty(robot_contacts, obstacle, spec), [[-2.0, -11.0, -1.0]]
    )


def test_success_needs_every_goal_covered_within_the_radius():
    robots = np.array([[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 0.05]]])
    goals = np.array([[[0.05, 0.0], [1.0, 0.1]], [[0.0, 0.0], [1.0, 0.0]]])
    covered = rewards.covered_goals(robots, goals, 0.1)
    np.testing.assert_array_equal(covered, [[True, True], [True, False]])
    np.testing.assert_array_equal(covered.all(axis=1), [True, False])
