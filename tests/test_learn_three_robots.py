"""3-robot learning does not regress: MADDPG with the `strong` profile on spread_low_matched.

The paper's 3-robot task in the open arena (3 robots, 3 goals, 40 steps, all goals within
0.1 m at the last step), with the options the `strong` runs use (docs/MODEL.md: matched goal
term with per-robot credit, matched goal order). Measured (docs/LOG.md, "CI-sized"):
after 4,480 episodes (75-190 s here, depending on the load) the deterministic policy covers
every goal in 95 % (seed 0; 61 of 64 again on 2026-12-20, 65 s of training) and 100 % (seed
1) of 64 evaluation episodes, and in 30 % after 3,200; the `paper` profile reaches 0 % on the
3-robot tasks in 10,000 episodes. The bar, 85 % (55 of 64), leaves room for 6 more misses than
measured (other platforms' floating point), and fails a learner that falls back toward the
3,200-episode figure."""

from __future__ import annotations

import pytest

from mh_mujoco.learn.commands import evaluate
from mh_mujoco.learn.trainer import TrainConfig, train

EPISODES, EVAL_EPISODES, EVAL_SEED = 4480, 64, 123
MIN_SUCCESS = 0.85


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
