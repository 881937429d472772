"""The PettingZoo adapter against PettingZoo's own checkers and its conventions."""

import types
from functools import partial

import numpy as np
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    state_test,
)
from pettingzoo.test.render_test import collect_render_results

import mh_mujoco
from mh_mujoco import pettingzoo as zoo


def random_actions(env, rng):
    return {agent: rng.uniform(0, 1, 5).astype(np.float32) for agent in env.agents}


@pytest.mark.parametrize("task", ["spread_mid", "spread_low_diffdrive"])
def test_parallel_api(task):
    parallel_api_test(mh_mujoco.parallel_env(task), num_cycles=60)


def test_parallel_seed():
    parallel_seed_test(partial(mh_mujoco.parallel_env, "spread_low"), num_cycles=50)


def test_aec_api():
    api_test(zoo.env("spread_mid"), num_cycles=45)
    # finite bounds where the observation has them: only the velocities (2, 3) are unbounded
    box = zoo.parallel_env("spread_mid").observation_space("robot_0")
    unbounded = np.flatnonzero(~(np.isfinite(box.low) & np.isfinite(box.high)))
    assert unbounded.tolist() == [2, 3]


def test_max_cycles_and_state():
    module = types.SimpleNamespace(
        parallel_env=partial(zoo.parallel_env, "spread_low"), env=partial(zoo.env, "spread_low")
    )
    max_cycles_test(module)
    state_test(zoo.env("spread_low"), zoo.parallel_env("spread_low"), num_cycles=12)


def test_an_episode_by_the_conventions():
    env = mh_mujoco.parallel_env("spread_low", max_cycles=12)
    rng = np.random.default_rng(0)
    obs, infos = env.reset(seed=3)
    assert set(obs) == {"robot_0", "robot_1", "robot_2"}
    assert set(infos["robot_0"]) == {"success", "coverage", "worst_goal_distance"}
    assert env.state().shape == env.state_space.shape == (4 * 3 + 2 * 3,)
    box = env.observation_space("robot_0")
    assert np.isfinite(box.low[:2]).all() and np.isinf(box.low[2:4]).all()
    for t in range(12):
        obs, rewards, terminations, truncations, infos = env.step(random_actions(env, rng))
        assert all(box.contains(o) for o in obs.values())
        assert set(infos["robot_1"]) == {"success", "coverage", "worst_goal_distance"}
        assert all(truncations.values()) == (t == 11) and not any(terminations.values())
    assert env.agents == [] and all(np.isfinite(v) for v in rewards.values())
    for key in ("success", "coverage", "worst_goal_distance"):  # the episode's, at its end
        assert infos["robot_0"][key] == pytest.approx(env.last_episode[key])
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(random_actions(types.SimpleNamespace(agents=env.possible_agents), rng))


def test_seed_defaults_to_fresh_entropy_and_reset_seed_repeats():
    first = mh_mujoco.parallel_env("spread_low").reset()[0]["robot_0"]
    second = mh_mujoco.parallel_env("spread_low").reset()[0]["robot_0"]
    assert not np.array_equal(first, second)
    again = [mh_mujoco.parallel_env("spread_low").reset(seed=7)[0]["robot_0"] for _ in range(2)]
    np.testing.assert_array_equal(*again)


def test_out_of_range_actions_are_clipped_and_bad_ones_refused():
    envs = [mh_mujoco.parallel_env("spread_low", seed=1) for _ in range(2)]
    results = []
    for env, scale in zip(envs, (1.0, 3.0), strict=True):
        env.reset(seed=1)
        action = np.array([0, 0, 1, 0, 1], np.float32) * scale  # right and up, beyond 1
        results.append(env.step({agent: action for agent in env.agents})[0]["robot_0"])
    np.testing.assert_array_equal(*results)
    env = envs[0]
    with pytest.raises(ValueError, match="missing"):
        env.step({"robot_0": np.zeros(5)})
    with pytest.raises(ValueError, match="shape"):
        env.step({agent: np.zeros(4) for agent in env.agents})


def test_bad_arguments_say_what_is_valid():
    with pytest.raises(ValueError, match="rgb_array"):
        mh_mujoco.parallel_env("spread_low", render_mode="human")
    with pytest.raises(ValueError, match="max_cycles"):
        mh_mujoco.parallel_env("spread_low", max_cycles=0)
    with pytest.raises(ValueError, match="spread_low"):  # the known task names
        mh_mujoco.parallel_env("no_such_task")


def test_render_rgb_array():
    env = zoo.env("spread_low", render_mode="rgb_array", width=96, height=80)
    frames = collect_render_results(env)
    assert all(f.shape == (80, 96, 3) and f.dtype == np.uint8 for f in frames)
    assert frames[0].std() > 0  # a picture, not a blank
    assert env.metadata["render_modes"] == ["rgb_array"] and env.metadata["render_fps"] == 10
    env.close()
    silent = mh_mujoco.parallel_env("spread_low")
    silent.reset(seed=0)
    assert silent.render() is None
