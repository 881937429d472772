"""The learner benchmark runs and reports the figures `mh-mujoco bench` needs."""

from __future__ import annotations

import torch

from mh_mujoco.learn.bench import NaiveAgent, bench_learners, naive_update
from mh_mujoco.learn.maddpg import PROFILES, ActorCriticGroup, update_group


def test_naive_loop_computes_the_same_update_as_the_batched_group():
    profile = PROFILES["paper"]
    g = torch.Generator().manual_seed(0)
    group = ActorCriticGroup(
        num_agents=3, obs_dim=14, profile=profile, centralised=True, generator=g
    )
    naive = [NaiveAgent(group, i) for i in range(3)]
    batch = {
        "obs": torch.randn(64, 3, 14, generator=g),
        "action": torch.rand(64, 3, 5, generator=g),
        "reward": torch.randn(64, 3, generator=g),
        "next_obs": torch.randn(64, 3, 14, generator=g),
    }
    update_group(group, batch, torch.Generator().manual_seed(1))
    naive_update(naive, profile, batch, torch.Generator().manual_seed(1))
    for i, agent in enumerate(naive):  # the critic step does not depend on the Gumbel noise
        torch.testing.assert_close(
            agent.critic[0].weight, group.critic.weights[0][i], rtol=1e-4, atol=1e-5
        )
        torch.testing.assert_close(
            agent.target_critic[0].weight, group.target_critic.weights[0][i], rtol=1e-4, atol=1e-5
        )


def test_bench_learners_quick():
    result = bench_learners(quick=True)
    for key in ("learner_updates_per_s", "naive_learner_updates_per_s", "train_env_steps_per_s"):
        assert result[key] > 0
    assert result["learner_updates_per_s"] > result["naive_learner_updates_per_s"]
