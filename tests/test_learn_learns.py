"""Each algorithm learns an easy task: one robot, one goal, the open low arena.

The trained deterministic policy's return must beat the random policy's (uniform actions, the
same evaluation episodes) by a wide margin after about 6 s of training (1280 episodes, B = 64;
measured: random -130, DDPG and MADDPG -49 with 78 % success, MH-DDPG -77).
"""

from __future__ import annotations

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.evaluate import run_episodes, summarise
from mh_mujoco.learn.commands import evaluate
from mh_mujoco.learn.trainer import TrainConfig, train
from mh_mujoco.policies import RandomPolicy
from mh_mujoco.task import TaskSpec

EASY = TaskSpec(name="easy_one_robot", arena="low", num_robots=1, num_goals=1)
EVAL_EPISODES, EVAL_SEED = 64, 123


@pytest.fixture(scope="module")
def random_return() -> float:
    env = mh_mujoco.make_env(EASY, num_envs=EVAL_EPISODES, seed=EVAL_SEED, flat=True)
    policy = RandomPolicy(np.random.default_rng(EVAL_SEED))
    return summarise(run_episodes(env, policy, EVAL_EPISODES, EVAL_SEED))["return_mean"]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ddpg", "maddpg", "mhddpg"])
def test_algorithm_beats_random_policy_on_easy_task(tmp_path, algo, random_return):
    config = TrainConfig(
        task=EASY,
        algo=algo,
        episodes=1280,
        num_envs=64,
        seed=0,
        out=tmp_path / algo,
        update_every=64,
        progress=False,
    )
    result = evaluate(train(config), EVAL_EPISODES, EVAL_SEED)
    # returns are negative distances: "well above" = at least 25% closer on average
    assert result["return_mean"] > random_return + 0.25 * abs(random_return), (
        result,
        random_return,
    )
    if algo != "mhddpg":  # the flat learners also reach the goal (random: 0 %; measured 78 %)
        assert result["success_rate"] > 0.3, result
