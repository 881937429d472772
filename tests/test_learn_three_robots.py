"""3-robot learning does not regress: MADDPG with the `strong` profile on spread_low_matched.

The paper's 3-robot task in the open arena (3 robots, 3 goals, 40 steps, all goals within
0.1 m at the last step), with the options the `strong` runs use (docs/MODEL.md: matched goal
term with per-robot credit, matched goal order). Measured (docs/LEARNING_LOG.md, "CI-sized"):
after 3,200 episodes the deterministic policy covers every goal in {MEASURED} of 64 evaluation
episodes; the `paper` profile and random actions in none. The threshold leaves a wide margin.
"""

from __future__ import annotations

import pytest

from mh_mujoco.learn.commands import evaluate
from mh_mujoco.learn.trainer import TrainConfig, train

EPISODES, EVAL_EPISODES, EVAL_SEED = 3200, 64, 123
MIN_SUCCESS = 0.3


@pytest.mark.slow
def test_maddpg_strong_covers_all_three_goals(tmp_path):
    config = TrainConfig(
        task="spread_low_matched",
        algo="maddpg",
        profile="strong",
        episodes=EPISODES,
        num_envs=64,
        seed=0,
        out=tmp_path / "run",
        progress=False,
    )
    result = evaluate(train(config), EVAL_EPISODES, EVAL_SEED)
    assert result["success_rate"] >= MIN_SUCCESS, result
