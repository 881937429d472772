"""Invariants of the batched HierarchyEnv over every registered task."""

import dataclasses

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.task import LevelSpec, load_task, task_names

TASKS = task_names()


def run_episode(env, seed=0, action_seed=1):
    rng = np.random.default_rng(action_seed)
    env.reset(seed=seed)
    steps, trace = [], []
    while True:
        step = env.step(rng.uniform(size=(env.num_envs, env.num_robots, 5)))
        steps.append(step)
        if step.level == 0:
            trace.append(env.real.positions().copy())
        if step.episode_end:
            return steps, np.array(trace)


@pytest.mark.parametrize("name", TASKS)
def test_task_builds_resets_and_steps(name):
    env = mh_mujoco.make_env(name, num_envs=3, seed=0)
    task = load_task(name)
    obs = env.reset()
    assert env.acting_level == task.num_levels - 1
    assert obs.shape == (3, task.num_robots, env.obs_dim(task.num_levels - 1))
    assert obs.dtype == np.float32 and np.isfinite(obs).all()
    steps, trace = run_episode(env)
    real = [s for s in steps if s.level == 0]
    assert len(real) == task.episode_steps
    # each level k acts prod(H_j, j >= k) times per episode
    for k in range(task.num_levels):
        expected = int(np.prod([lv.horizon for lv in task.levels[k:]]))
        assert sum(s.level == k for s in steps) == expected
    for s in steps:
        assert s.reward.shape == (3, task.num_robots) and s.reward.dtype == np.float32
        assert s.obs.shape == s.next_obs.shape == (3, task.num_robots, env.obs_dim(s.level))
        assert np.isfinite(s.reward).all() and np.isfinite(s.next_obs).all()
    episode = steps[-1].episode
    assert set(episode) == {
        "return",
        "success",
        "coverage",
        "collisions",
        "obstacle_hits",
        "faults",
        "worst_goal_distance",
    }
    assert (episode["faults"] == 0).all()
    np.testing.assert_array_equal(
        episode["success"], episode["worst_goal_distance"] <= task.success_radius
    )
    assert all(v.shape == (3,) and np.isfinite(v).all() for v in episode.values())
    assert np.isfinite(trace).all()
    # robots stay inside the playable bounds
    low, high = env.arena.bounds
    assert (trace >= low - 1e-6).all() and (trace <= high + 1e-6).all()


@pytest.mark.parametrize("name", TASKS)
def test_same_seed_same_trajectory(name):
    a = run_episode(mh_mujoco.make_env(name, num_envs=2, seed=5), seed=7)[1]
    b = run_episode(mh_mujoco.make_env(name, num_envs=2, seed=5), seed=7)[1]
    c = run_episode(mh_mujoco.make_env(name, num_envs=2, seed=5), seed=8)[1]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("name", TASKS)
def test_spawns_are_valid(name):
    env = mh_mujoco.make_env(name, num_envs=32, seed=3)
    env.reset()
    positions, radius = env.real.positions(), env.scene.robot.radius
    gaps = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    gaps[:, np.arange(env.num_robots), np.arange(env.num_robots)] = np.inf
    assert gaps.min() >= 2 * radius
    assert env.real.grid.is_free(positions).all()
    in_region = np.zeros(positions.shape[:2], dtype=bool)
    for low, high in env.arena.spawn_regions:
        in_region |= ((positions >= low - 0.05) & (positions <= high + 0.05)).all(-1)
    assert in_region.all()
    goal_gaps = np.linalg.norm(env.goals[:, :, None] - env.goals[:, None], axis=-1)
    goal_gaps[:, np.arange(env.num_goals), np.arange(env.num_goals)] = np.inf
    assert goal_gaps.min() >= env.task.min_goal_separation
    robot, obstacle = env.real.contacts()
    assert robot.sum() == 0 and obstacle.sum() == 0


def _polar(origin: np.ndarray, target: np.ndarray) -> np.ndarray:
    delta = target - origin
    return np.stack((np.hypot(delta[:, 0], delta[:, 1]), np.arctan2(delta[:, 1], delta[:, 0])), -1)


def _expected_observation(positions, velocities, targets_of) -> np.ndarray:
    """The documented layout, robot by robot: [x, y, vx, vy, (distance, angle) to each of
    `targets_of(i)` (B, G, 2), (distance, angle) to robots i+1, ..., i-1]."""
    n = positions.shape[1]
    rows = []
    for i in range(n):
        row = [positions[:, i], velocities[:, i]]
        targets = targets_of(i)
        row += [_polar(positions[:, i], targets[:, g]) for g in range(targets.shape[1])]
        row += [_polar(positions[:, i], positions[:, (i + j) % n]) for j in range(1, n)]
        rows.append(np.concatenate(row, axis=-1))
    return np.stack(rows, axis=1)


def _assert_observation(obs, expected):
    assert obs.shape == expected.shape
    np.testing.assert_allclose(obs[..., :4], expected[..., :4], atol=1e-5)
    np.testing.assert_allclose(obs[..., 4::2], expected[..., 4::2], atol=1e-5)  # distances
    turn = obs[..., 5::2] - expected[..., 5::2]  # angles, compared modulo 2 pi
    np.testing.assert_allclose(np.angle(np.exp(1j * turn)), 0.0, atol=1e-4)


def test_subgoal_passing_and_observation_layout():
    """Every slot of both levels' observations (positions, velocities, targets in order, the
    other robots in the order i+1, ..., i-1), with velocities whose x and y differ."""
    env = mh_mujoco.make_env("spread_low", num_envs=2, seed=0)
    n = env.num_robots
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(size=(2, n, 5))
    actions[..., 2] = 1.0  # right, and up or down at random
    top = env.step(actions)
    assert top.level == 1 and env.acting_level == 0
    np.testing.assert_allclose(env.subgoals[0], env.abstract[0].positions)
    abstract = env.abstract[0]
    assert (np.abs(abstract.velocities[..., 0] - abstract.velocities[..., 1]) > 1e-2).all()
    _assert_observation(
        env.observe(1),
        _expected_observation(abstract.positions, abstract.velocities, lambda i: env.goals),
    )
    for _ in range(3):  # the real robots get under way
        env.step(rng.uniform(size=(2, n, 5)))
    positions, velocities = env.real.positions(), env.real.velocities()
    assert (np.abs(velocities[..., 0] - velocities[..., 1]) > 1e-2).all()
    subgoals = env.subgoals[0]
    own_first = [[(i + j) % n for j in range(n)] for i in range(n)]  # own subgoal, i+1, ...
    _assert_observation(
        env.observe(0),
        _expected_observation(positions, velocities, lambda i: subgoals[:, own_first[i]]),
    )
    # level-0 reward: -sum_i d(robot_i, subgoal_i), shared
    step = env.step(np.zeros((2, n, 5)))
    expected = -np.linalg.norm(env.real.positions() - env.subgoals[0], axis=-1).sum(-1)
    penalty_free = step.reward.max(axis=1)
    np.testing.assert_allclose(penalty_free, expected, atol=1e-4)


def test_abstract_robots_keep_their_state_in_paper_mode_and_resync_in_anchor_mode():
    for anchor in (False, True):
        task = dataclasses.replace(load_task("spread_low"), anchor=anchor)
        env = mh_mujoco.make_env(task, num_envs=2, seed=0)
        env.reset(seed=0)
        right = np.zeros((2, 3, 5))
        right[..., 2] = 1.0
        env.step(right)  # abstract robots jump right by 1.2 m
        for _ in range(env.horizons[0]):
            env.step(np.zeros((2, 3, 5)))  # real robots stay roughly put
        assert env.acting_level == 1
        abstract, real = env.abstract[0].positions, env.real.positions()
        if anchor:
            np.testing.assert_allclose(
                abstract, np.clip(real, env.abstract[0].low, env.abstract[0].high)
            )
        else:
            assert np.abs(abstract - real).max() > 0.5


def test_flat_env_rewards_coverage_against_goals():
    env = mh_mujoco.make_env("spread_low", num_envs=2, seed=0, flat=True)
    assert env.num_levels == 1 and env.horizons == (40,)
    env.reset(seed=1)
    step = env.step(np.zeros((2, 3, 5)))
    d = np.linalg.norm(env.real.positions()[:, :, None] - env.goals[:, None], axis=-1)
    np.testing.assert_allclose(step.reward.max(axis=1), -d.min(axis=1).sum(axis=1), atol=1e-4)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((2, 3, 4)),
        np.zeros((3, 3, 5)),
        np.full((2, 3, 5), np.nan),
        np.full((2, 3, 5), np.inf),
    ],
)
def test_bad_actions_raise_value_error_with_expected_shape(bad):
    env = mh_mujoco.make_env("spread_low", num_envs=2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match=r"\(2, 3, 5\)"):
        env.step(bad)


def test_step_before_reset_is_refused():
    env = mh_mujoco.make_env("spread_low", num_envs=1, seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((1, 3, 5)))


def test_three_levels_schedule():
    task = dataclasses.replace(
        load_task("spread_low"),
        levels=(
            LevelSpec(sensitivity=5.0, horizon=2),
            LevelSpec(sensitivity=10.0, horizon=3),
            LevelSpec(sensitivity=30.0, horizon=2),
        ),
    )
    env = mh_mujoco.make_env(task, num_envs=1, seed=0)
    env.reset()
    order = []
    while True:
        step = env.step(np.full((1, 3, 5), 0.5))
        order.append(step.level)
        if step.episode_end:
            break
    assert order == ([2] + [1, 0, 0] * 3) * 2
    assert env.obs_dim(2) == 4 + 2 * 3 + 2 * 2 and env.obs_dim(1) == 4 + 2 * 3 + 2 * 2


def test_diverging_physics_is_detected_reset_and_counted():
    env = mh_mujoco.make_env("spread_mid", num_envs=3, seed=0, flat=True)
    env.reset(seed=0)
    env.step(np.zeros((3, 3, 5)))
    env.real.qvel[1] = 1e12  # env 1 blows up
    step = env.step(np.zeros((3, 3, 5)))
    assert np.isfinite(step.next_obs).all() and np.isfinite(step.reward).all()
    positions = env.real.positions()
    assert env.real.grid.is_free(positions[1]).all()  # re-spawned on free space
    assert np.abs(env.real.velocities()[1]).max() == 0.0
    while not step.episode_end:
        step = env.step(np.zeros((3, 3, 5)))
    np.testing.assert_array_equal(step.episode["faults"], [0, 1, 0])


def test_single_robot_without_obstacles():
    task = dataclasses.replace(load_task("spread_low"), num_robots=1, num_goals=1)
    env = mh_mujoco.make_env(task, num_envs=2, seed=0)
    steps, _ = run_episode(env)
    assert env.obs_dim(0) == 4 + 2 * 1 and env.obs_dim(1) == 4 + 2 * 1
    assert steps[-1].episode["collisions"].sum() == 0
