"""The real and abstract levels: scale, clipping, contacts, robots that move as commanded."""

import numpy as np

import mh_mujoco
from mh_mujoco.abstract import AbstractLevel
from mh_mujoco.sim.robots import command_from_velocity


def test_abstract_displacement_is_scaled_by_mu_ratio_and_clipped():
    level = AbstractLevel(
        num_envs=2,
        num_robots=1,
        bounds=np.array([[-2.0, -2.0], [2.0, 2.0]]),
        sensitivity_ratio=30 / 5,
        top_speed=2.0,
        dt=0.1,
        margin=0.1,
    )
    level.reset(np.arange(2), np.array([[[0.0, 0.0]], [[1.5, 0.0]]]))
    actions = np.zeros((2, 1, 5))
    actions[..., 2] = 1.0  # right
    actions[..., 3] = 0.5  # half down
    positions = level.step(actions)
    np.testing.assert_allclose(positions[0, 0], [1.2, -0.6])  # 6 * 2 m/s * 0.1 s = 1.2 m
    np.testing.assert_allclose(positions[1, 0], [1.9, -0.6])  # clipped to 2 - 0.1
    np.testing.assert_allclose(level.velocities[0, 0], [12.0, -6.0])


def _drive(task, steps):
    env = mh_mujoco.make_env(task, num_envs=1, seed=0, flat=True)
    env.reset()
    start = np.array([[[-1.0, -1.5], [0.0, -1.0], [-1.5, 1.5]]])
    env.real.reset(np.arange(1), start, env.goals)  # diff-drive robots face +x
    actions = np.zeros((1, 3, 5))
    actions[0, 0, 4] = 1.0  # robot 0 up
    actions[0, 1, 2] = 1.0  # robot 1 right
    for _ in range(steps):
        env.step(actions)
    return env.real.positions() - start


def test_point_mass_moves_in_commanded_direction():
    moved = _drive("spread_low", 10)
    assert moved[0, 0, 1] > 0.5 and abs(moved[0, 0, 0]) < 0.05
    assert moved[0, 1, 0] > 0.5 and abs(moved[0, 1, 1]) < 0.05
    assert np.abs(moved[0, 2]).max() < 0.01


def test_diff_drive_turns_and_drives_towards_the_command():
    moved = _drive("spread_low_diffdrive", 20)
    assert moved[0, 0, 1] > 0.3  # turned from +x to +y and drove
    assert moved[0, 1, 0] > 0.5 and abs(moved[0, 1, 1]) < 0.1
    assert np.abs(moved[0, 2]).max() < 0.02


def test_point_mass_top_speed_is_mu0_over_damping():
    env = mh_mujoco.make_env("spread_low", num_envs=1, seed=0, flat=True)
    env.reset()
    env.real.reset(np.arange(1), np.array([[[-1.8, -1.5], [-1.8, 0.0], [-1.8, 1.5]]]), env.goals)
    actions = np.zeros((1, 3, 5))
    actions[..., 2] = 1.0
    for _ in range(15):
        env.step(actions)
    np.testing.assert_allclose(env.real.velocities()[0, :, 0], 2.0, rtol=0.03)


def test_robot_robot_contact_is_reported_for_both_robots():
    env = mh_mujoco.make_env("spread_low", num_envs=2, seed=0, flat=True)
    env.reset()
    start = np.array([[[-0.3, 0.0], [0.3, 0.0], [1.5, -1.5]]] * 2)
    env.real.reset(np.arange(2), start, env.goals)
    actions = np.zeros((2, 3, 5))
    actions[0, 0, 2] = actions[0, 1, 1] = 1.0  # env 0: robots 0 and 1 drive into each other
    touched = np.zeros((2, 3))
    for _ in range(6):
        env.step(actions)
        touched += env.real.contacts()[0]
    assert touched[0, 0] > 0 and touched[0, 1] > 0 and touched[0, 2] == 0
    assert touched[1].sum() == 0


def test_obstacle_contact_and_penalty():
    env = mh_mujoco.make_env("spread_mid", num_envs=1, seed=0, flat=True)
    env.reset()
    footprint = env.arena.obstacle_footprints[0]
    centre = footprint.mean(axis=0)
    extent = np.abs(footprint - centre).max()
    robot0 = centre - np.array([extent + 0.35, 0.0])
    free = env.real.sample_spawns(np.random.default_rng(0), 1)[0]
    start = np.array([[robot0, free[1], free[2]]])
    env.real.reset(np.arange(1), start, env.goals)
    actions = np.zeros((1, 3, 5))
    actions[0, 0] = command_from_velocity(np.array([2.0, 0.0]), 2.0)
    hits, rewards = 0, []
    for _ in range(10):
        step = env.step(actions)
        hit = env.real.contacts()[1][0, 0]
        hits += hit
        if hit:
            rewards.append(step.reward[0, 0] - step.reward[0, 1])
    assert hits > 0
    assert min(rewards) <= -9.0  # the obstacle term (-10) on robot 0 only
