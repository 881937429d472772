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


def test_assigned_term_pairs_robot_i_with_goal_i():
    robots = np.array([[[0.0, 0.0], [3.0, 0.0]]])
    goals = np.array([[[3.0, 4.0], [3.0, 1.0]]])
    np.testing.assert_allclose(rewards.assigned_term(robots, goals), [-6.0])
    # the coverage form lets robot 1 cover goal 0 instead: min(5, 4) + min(3.16, 1)
    assigned = RewardSpec(goal_term="assigned")
    np.testing.assert_allclose(rewards.task_goal_term(robots, goals, assigned), [-6.0])
    np.testing.assert_allclose(rewards.task_goal_term(robots, goals, RewardSpec()), [-5.0])


def test_assigned_task_rewards_the_flat_and_top_levels_with_the_assigned_term():
    import mh_mujoco

    for flat in (True, False):
        env = mh_mujoco.make_env("spread_low_assigned", num_envs=4, seed=3, flat=flat)
        env.reset(seed=3)
        rng = np.random.default_rng(0)
        step = env.step(rng.uniform(size=(4, 3, 5)))
        level = env.num_levels - 1  # the first step is the top level's
        positions, _ = env.level_state(step.level)
        expected = rewards.assigned_term(positions, env.goals)
        if step.level == 0:
            assert level == 0
            assert step.info["contacts/robot"] == step.info["contacts/obstacle"] == 0
            np.testing.assert_allclose(step.reward, np.repeat(expected[:, None], 3, 1), 1e-5)
        else:
            np.testing.assert_allclose(step.reward, np.repeat(expected[:, None], 3, 1), 1e-5)
