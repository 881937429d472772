"""Each algorithm learns an easy task: one robot, one goal, the open low arena.

With the `paper` profile the trained deterministic policy must beat the random policy's return
(uniform actions, the same evaluation episodes) by a wide margin and reach the goal (within the
0.1 m success radius at the last real step) in a good share of the episodes, where the random
policy never does. Measured (64 eval episodes, seeds 0 / 1): DDPG and MADDPG after 1280
episodes (~6 s) -47 return, 97 / 100 % success; MH-DDPG after 2560 episodes (~25 s) -49 return,
91 / 78 % success (66 / 89 % since the `paper` profile runs the autograd update, the same update
up to rounding; docs/BENCHMARKS.md, "Same results"); random -130, 0 %. Before the `paper` profile's update schedule was tuned
(one update round per 512 transitions, actor loss on a Gumbel sample, polar inputs only)
MH-DDPG reached 0 %.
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
# MH-DDPG's top level gets 5 transitions per episode (level 0: 40), so it gets more episodes
EPISODES = {"ddpg": 1280, "maddpg": 1280, "mhddpg": 2560}
MIN_SUCCESS = {"ddpg": 0.6, "maddpg": 0.6, "mhddpg": 0.3}


@pytest.fixture(scope="module")
def random_result() -> dict:
    env = mh_mujoco.make_env(EASY, num_envs=EVAL_EPISODES, seed=EVAL_SEED, flat=True)
    policy = RandomPolicy(np.random.default_rng(EVAL_SEED))
    return summarise(run_episodes(env, policy, EVAL_EPISODES, EVAL_SEED))


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ddpg", "maddpg", "mhddpg"])
def test_algorithm_reaches_the_goal_on_easy_task(tmp_path, algo, random_result):
    config = TrainConfig(
        task=EASY,
        algo=algo,
        episodes=EPISODES[algo],
        num_envs=64,
        seed=0,
        out=tmp_path / algo,
        progress=False,
    )
    result = evaluate(train(config), EVAL_EPISODES, EVAL_SEED)
    random_return = random_result["return_mean"]
    assert random_result["success_rate"] == 0.0, random_result
    # returns are negative distances: "well above" = at least 25% closer on average
    assert result["return_mean"] > random_return + 0.25 * abs(random_return), (
        result,
        random_return,
    )
    assert result["success_rate"] > MIN_SUCCESS[algo], result
