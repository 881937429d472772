"""The learner benchmark runs and reports the figures `mh-mujoco bench` needs."""

from __future__ import annotations

import math

import pytest
import torch

from mh_mujoco.learn.bench import NaiveAgent, bench_learners, naive_update
from mh_mujoco.learn.maddpg import PROFILES, ActorCriticGroup, update_group

UPDATES = 3  # rounds in a row: the Adam moments and the soft targets of round 1 feed round 2


def _batch(generator: torch.Generator, agents: int, obs_dim: int) -> dict[str, torch.Tensor]:
    return {
        "obs": torch.randn(64, agents, obs_dim, generator=generator),
        "action": torch.softmax(torch.randn(64, agents, 5, generator=generator), -1),
        "reward": torch.randn(64, agents, generator=generator),
        "next_obs": torch.randn(64, agents, obs_dim, generator=generator),
    }


def _naive_params(agent: NaiveAgent, net: str) -> list[torch.Tensor]:
    return list(getattr(agent, net).parameters())


def _group_params(group: ActorCriticGroup, net: str, i: int) -> list[torch.Tensor]:
    """Member i's (weight, bias) of every layer of a batched net, in nn.Linear's layout."""
    batched = getattr(group, net)
    params = []
    for weight, bias in zip(batched.weights, batched.biases, strict=True):
        params += [weight[i], bias[i, :, 0]]
    return params


@pytest.mark.parametrize(
    ("profile_name", "centralised"),
    [("paper", True), ("paper", False), ("maddpg-reference", True)],
    ids=["paper-maddpg", "paper-ddpg", "reference-maddpg"],
)
def test_naive_loop_computes_the_same_update_as_the_batched_group(profile_name, centralised):
    """Actor, critic and both targets of every agent agree after a few rounds: the paper's
    deterministic actor loss, and the reference's Gumbel-sampled actor loss and critic target
    with gradient clipping (the same noise, drawn in the same order)."""
    profile = PROFILES[profile_name]
    g = torch.Generator().manual_seed(0)
    group = ActorCriticGroup(
        num_agents=3, obs_dim=14, profile=profile, centralised=centralised, generator=g
    )
    naive = [NaiveAgent(group, i) for i in range(3)]
    before = [[p.detach().clone() for p in _naive_params(a, "actor")] for a in naive]
    batch_generator = torch.Generator().manual_seed(2)
    batched_noise, naive_noise = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    for _ in range(UPDATES):
        batch = _batch(batch_generator, 3, 14)
        update_group(group, batch, batched_noise)
        naive_update(naive, profile, batch, naive_noise)
    for i, agent in enumerate(naive):
        for net in ("critic", "actor", "target_critic", "target_actor"):
            pairs = zip(_naive_params(agent, net), _group_params(group, net, i), strict=True)
            for mine, theirs in pairs:
                torch.testing.assert_close(
                    mine, theirs, rtol=1e-4, atol=2e-5, msg=lambda m, net=net: f"{net}: {m}"
                )
        moved = max(
            (p - b).abs().max().item()
            for p, b in zip(_naive_params(agent, "actor"), before[i], strict=True)
        )
        assert moved > 1e-3  # the comparison is of an actor that learned, not of two copies
    # both drew the same random numbers, as many as the profile's update samples
    assert torch.equal(torch.rand(4, generator=batched_noise), torch.rand(4, generator=naive_noise))


def test_bench_learners_quick():
    """The figures are present and well formed (no speed is asserted: timings depend on the
    machine and its load)."""
    result = bench_learners(quick=True)
    for key in (
        "learner_updates_per_s",
        "naive_learner_updates_per_s",
        "train_env_steps_per_s",
        "train_env_steps_per_s_mhddpg_paper",
        "train_env_steps_per_s_mhddpg_paper_1_thread",
        "train_env_steps_per_s_maddpg_paper",
        "recipe_train_env_steps_per_s",
        "seeds_3_over_1",
        "seeds_3_over_1_bfloat16",
    ):
        assert math.isfinite(result[key]) and result[key] > 0, key
    assert result["learner_speedup"] == pytest.approx(
        result["learner_updates_per_s"] / result["naive_learner_updates_per_s"]
    )
    assert (result["learner_batch"], result["learner_agents"], result["torch_threads"]) == (
        1024,
        3,
        1,
    )
