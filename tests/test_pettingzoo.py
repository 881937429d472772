import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import mh_mujoco


@pytest.mark.parametrize("task", ["spread_mid", "spread_low_diffdrive"])
def test_parallel_api(task):
    parallel_api_test(mh_mujoco.parallel_env(task), num_cycles=60)


def test_episode_ends_with_truncation_after_T_steps():
    env = mh_mujoco.parallel_env("spread_low")
    obs, infos = env.reset(seed=3)
    assert set(obs) == {"robot_0", "robot_1", "robot_2"}
    for _t in range(40):
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)
    assert all(truncations.values()) and env.agents == []
    assert "success" in infos["robot_0"]["episode"]
    assert all(np.isfinite(v) for v in rewards.values())
