"""TaskSpec.heading_view: real robots observe their heading (cosine, sine) after their rays.

Checked: the two values are the robots' yaw as the physics has it, they end level 0's
observation only, the rest of the observation is unchanged, bounds and the learners' view of
the tail follow, the default keeps every fingerprint, and a diff-drive run trains and evaluates.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from mh_mujoco.env import make_env
from mh_mujoco.learn.commands import evaluate
from mh_mujoco.learn.nets import cartesian_dim, cartesian_features
from mh_mujoco.learn.trainer import TrainConfig, train
from mh_mujoco.suite import FINGERPRINTS, suite_task, task_fingerprint
from mh_mujoco.task import LevelSpec, RangeSensing, TaskSpec, load_task

TASK = TaskSpec(
    name="heading",
    arena="mid",
    robot="diff_drive",
    num_robots=2,
    num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=4), LevelSpec(sensitivity=30.0, horizon=3)),
    sensing=RangeSensing(num_rays=4, max_range=1.0, levels=(0,)),
)


def _pair(task):
    plain = make_env(task, num_envs=3, seed=11)
    seen = make_env(dataclasses.replace(task, heading_view=True), num_envs=3, seed=11)
    plain.reset(seed=5)
    seen.reset(seed=5)
    return plain, seen


def test_level_0_ends_with_the_robots_heading_and_keeps_the_rest():
    plain, seen = _pair(TASK)
    rng = np.random.default_rng(0)
    steps = 0
    while steps < 6 or seen.acting_level != 0:  # turn the robots: the heading must follow
        action = rng.uniform(0, 1, (3, 2, 5))
        plain.step(action)
        seen.step(action)
        steps += 1
    obs, base = seen.observe(0), plain.observe(0)
    assert obs.shape[-1] == base.shape[-1] + 2 == seen.obs_dim(0)
    np.testing.assert_array_equal(obs[..., :-2], base)
    yaw = seen.real.headings()
    assert np.abs(yaw).max() > 0.05  # the robots did turn
    np.testing.assert_allclose(obs[..., -2], np.cos(yaw), atol=1e-6)
    np.testing.assert_allclose(obs[..., -1], np.sin(yaw), atol=1e-6)
    assert seen.obs_dim(1) == plain.obs_dim(1)  # abstract robots have no heading
    low, high = seen.obs_bounds(0)
    assert low.shape == high.shape == (seen.obs_dim(0),)
    assert (low[-2:] == -1).all() and (high[-2:] == 1).all()
    assert (low[-6:-2] == 0).all() and (high[-6:-2] == 1).all()  # the rays before it


def test_the_tail_is_rays_then_heading_and_cartesian_features_leave_it():
    task = dataclasses.replace(TASK, heading_view=True)
    assert task.tail_columns(0) == 4 + 2 and task.tail_columns(1) == 0
    assert task.flat().tail_columns(0) == 6
    assert dataclasses.replace(task, sensing=RangeSensing()).tail_columns(0) == 2
    env = make_env(task, num_envs=2, seed=0)
    env.reset(seed=1)
    obs = torch.as_tensor(env.observe(0))
    features = cartesian_features(obs, env.tail_count(0))
    assert features.shape[-1] == cartesian_dim(env.obs_dim(0), env.tail_count(0))
    np.testing.assert_array_equal(features[..., : obs.shape[-1]], obs)
    pairs = (env.obs_dim(0) - 4 - env.tail_count(0)) // 2
    assert features.shape[-1] - obs.shape[-1] == 2 * pairs


def test_the_default_changes_no_fingerprint_and_the_option_does():
    for name, fingerprint in FINGERPRINTS.items():
        assert task_fingerprint(suite_task(name).spec()) == fingerprint
    spec = load_task("spread_high_nearest_path")
    assert task_fingerprint(dataclasses.replace(spec, heading_view=True)) != task_fingerprint(spec)
    assert TaskSpec.from_dict(dataclasses.replace(spec, heading_view=True).to_dict()).heading_view


def test_a_point_mass_reads_heading_one_zero():
    _, seen = _pair(dataclasses.replace(TASK, robot="point_mass"))
    np.testing.assert_array_equal(seen.observe(0)[..., -2:], np.tile([1.0, 0.0], (3, 2, 1)))


@pytest.mark.parametrize("algo", ["mhddpg", "maddpg"])
def test_a_diff_drive_run_with_heading_trains_and_evaluates(tmp_path, algo):
    config = TrainConfig(
        task=dataclasses.replace(TASK, heading_view=True),
        algo=algo,
        episodes=8,
        num_envs=4,
        out=tmp_path / "run",
        seed=2,
        update_every=8,
        learning_starts=16,
        batch_size=16,
        buffer_capacity=5000,
        progress=False,
        profile="strong",
    )
    run_dir = train(config)
    figures = evaluate(run_dir, episodes=4, seed=100000)
    assert 0.0 <= figures["success_rate"] <= 1.0
