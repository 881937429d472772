"""Batched networks, replay buffer and the actor-critic update on hand-checkable problems."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch

from mh_mujoco.learn.buffer import ReplayBuffer, buffer_bytes
from mh_mujoco.learn.maddpg import (
    PROFILES,
    ActorCriticGroup,
    critic_targets,
    feature_major,
    q_with_own_action,
    update_draws,
    update_group,
)
from mh_mujoco.learn.nets import BatchedMLP, clip_grad_per_member, gumbel_softmax


def numpy_mlp(net: BatchedMLP, member: int, x: np.ndarray) -> np.ndarray:
    """Reference forward of one member, written out in numpy."""
    layers = list(zip(net.weights, net.biases, strict=True))
    for index, (w, b) in enumerate(layers):
        x = x @ w[member].detach().numpy().T + b[member, :, 0].detach().numpy()
        if index < len(layers) - 1:
            x = np.maximum(x, 0.0)
    return x


def test_batched_mlp_matches_per_member_modules():
    g = torch.Generator().manual_seed(0)
    net = BatchedMLP(3, 7, 5, hidden_units=16, hidden_layers=2, generator=g)
    x = torch.randn(3, 11, 7, generator=g)  # (A, S, in)
    out = net(x.transpose(1, 2))  # feature-major (A, out, S)
    assert out.shape == (3, 5, 11)
    for member, module in enumerate(net.member_modules()):
        torch.testing.assert_close(out[member].T, module(x[member]))
        np.testing.assert_allclose(
            out[member].T.detach().numpy(),
            numpy_mlp(net, member, x[member].numpy()),
            rtol=1e-5,
            atol=1e-5,
        )
    shared = torch.randn(7, 11, generator=g)
    torch.testing.assert_close(net(shared), net(shared.expand(3, 7, 11)))


def test_gumbel_softmax_is_a_distribution_in_unit_box():
    g = torch.Generator().manual_seed(1)
    a = gumbel_softmax(torch.zeros(1000, 5), g)
    assert torch.all((a >= 0) & (a <= 1))
    torch.testing.assert_close(a.sum(-1), torch.ones(1000))
    # uniform logits: each component's argmax frequency ~ 1/5
    freq = torch.bincount(a.argmax(-1), minlength=5).float() / 1000
    assert torch.all((freq > 0.14) & (freq < 0.26))


def test_clip_grad_per_member_clips_each_agent_separately():
    p = torch.nn.Parameter(torch.zeros(2, 3))
    p.grad = torch.tensor([[3.0, 4.0, 0.0], [0.3, 0.0, 0.0]])
    clip_grad_per_member([p], 1.0)
    torch.testing.assert_close(p.grad[0].norm(), torch.tensor(1.0), rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(p.grad[1], torch.tensor([0.3, 0.0, 0.0]))


def test_replay_buffer_ring_and_state_round_trip():
    buf = ReplayBuffer(5, num_agents=2, obs_dim=3)
    for step in range(3):  # 3 x 2 rows into capacity 5: wraps
        obs = np.full((2, 2, 3), step, np.float32)
        buf.add(obs, np.zeros((2, 2, 5)), np.full((2, 2), step), obs + 1)
    assert len(buf) == 5 and buf.added == 6 and buf.cursor == 1
    assert buf.obs[0, 0, 0] == 2  # the oldest row (step 0, first env) was overwritten
    batch = buf.sample(64, np.random.default_rng(0))
    assert batch["obs"].shape == (64, 2, 3) and batch["reward"].shape == (64, 2)
    torch.testing.assert_close(batch["next_obs"], batch["obs"] + 1)
    other = ReplayBuffer(5, num_agents=2, obs_dim=3)
    other.load_state_dict(buf.state_dict())
    np.testing.assert_array_equal(other.obs, buf.obs)
    assert (other.size, other.cursor, other.added) == (5, 1, 6)


def test_full_level0_buffer_of_three_robots_fits_in_well_under_2gb():
    assert buffer_bytes(1_000_000, num_agents=3, obs_dim=14) == 408_000_000
    buf = ReplayBuffer(1_000_000, num_agents=3, obs_dim=14)  # lazily backed by the OS
    assert sum(a.nbytes for a in (buf.obs, buf.action, buf.reward, buf.next_obs)) < 0.5e9


def small_group(centralised: bool, **overrides) -> ActorCriticGroup:
    profile = dataclasses.replace(PROFILES["paper"], hidden_units=8, **overrides)
    return ActorCriticGroup(
        num_agents=2,
        obs_dim=3,
        profile=profile,
        centralised=centralised,
        generator=torch.Generator().manual_seed(3),
    )


@pytest.mark.parametrize("centralised", [False, True])
def test_critic_target_equals_hand_computation(centralised):
    group = small_group(centralised)
    g = torch.Generator().manual_seed(4)
    s = 6
    batch = {
        "obs": torch.randn(s, 2, 3, generator=g),
        "action": torch.rand(s, 2, 5, generator=g),
        "reward": torch.randn(s, 2, generator=g),
        "next_obs": torch.randn(s, 2, 3, generator=g),
    }
    y = critic_targets(group, batch, None).squeeze(1).numpy()  # (N, S)
    nxt = batch["next_obs"].numpy()
    for i in range(2):
        for row in range(s):
            logits = [numpy_mlp(group.target_actor, j, nxt[row, j]) for j in range(2)]
            acts = [np.exp(lg) / np.exp(lg).sum() for lg in logits]
            if centralised:
                x = np.concatenate([nxt[row].ravel(), np.concatenate(acts)])
            else:
                x = np.concatenate([nxt[row, i], acts[i]])
            q_next = numpy_mlp(group.target_critic, i, x)[0]
            expected = batch["reward"][row, i].item() + 0.97 * q_next
            assert y[i, row] == pytest.approx(expected, rel=1e-5, abs=1e-5)
    # and the reported critic loss is the MSE against exactly these targets
    obs, act = feature_major(batch["obs"]), feature_major(batch["action"])
    q = group.critic(group.critic_input(obs, act)).squeeze(1).detach().numpy()
    stats = update_group(group, batch, torch.Generator().manual_seed(0))
    assert stats["loss/critic"] == pytest.approx(((q - y) ** 2).mean(), rel=1e-5)


def test_centralised_own_action_input_replaces_only_agent_i():
    group = small_group(True)
    obs, act = torch.randn(2, 3, 4), torch.rand(2, 5, 4)  # feature-major (N, F, S)
    own = torch.full((2, 5, 4), 9.0)
    x = group.critic_input_own_action(obs, act, own)  # (N, 2*3 + 2*5, S)
    assert x.shape == (2, 16, 4)
    torch.testing.assert_close(x[0, :6], obs.flatten(0, 1))
    torch.testing.assert_close(x[0, 6:11], own[0])
    torch.testing.assert_close(x[0, 11:], act[1])
    torch.testing.assert_close(x[1, 6:11], act[0])
    torch.testing.assert_close(x[1, 11:], own[1])


@pytest.mark.parametrize("centralised", [False, True])
def test_actor_moves_toward_higher_q(centralised):
    """A one-step bandit: reward_i = a_i[2] (gamma 0). The critic learns it; the actors must
    put most of their mass on component 2."""
    group = small_group(centralised, gamma=0.0, lr=1e-2, tau=0.05)
    g = torch.Generator().manual_seed(5)
    rng = np.random.default_rng(5)
    obs = torch.randn(256, 2, 3, generator=g)
    start = group.act(obs, explore=False, generator=None)[..., 2].mean().item()
    for _ in range(300):
        o = torch.from_numpy(rng.standard_normal((128, 2, 3)).astype(np.float32))
        a = torch.from_numpy(rng.dirichlet(np.ones(5), size=(128, 2)).astype(np.float32))
        update_group(group, {"obs": o, "action": a, "reward": a[..., 2], "next_obs": o}, g)
    end = group.act(obs, explore=False, generator=None)[..., 2].mean().item()
    assert start < 0.35 and end > 0.8, (start, end)


@pytest.mark.parametrize("centralised", [False, True])
def test_q_with_own_action_equals_the_plain_critic_pass(centralised):
    group = small_group(centralised)
    g = torch.Generator().manual_seed(6)
    obs, act, own = (
        torch.randn(2, 3, 7, generator=g),
        torch.rand(2, 5, 7, generator=g),
        torch.rand(2, 5, 7, generator=g),
    )
    own.requires_grad_(True)
    fast = q_with_own_action(group, obs, act, own)
    plain = group.critic(group.critic_input_own_action(obs, act, own))
    torch.testing.assert_close(fast, plain)
    (grad_fast,) = torch.autograd.grad(fast.sum(), own)
    (grad_plain,) = torch.autograd.grad(plain.sum(), own)
    torch.testing.assert_close(grad_fast, grad_plain)


@pytest.mark.parametrize("profile_name", ["maddpg-reference", "strong"])
def test_random_numbers_drawn_ahead_give_the_same_update_rounds(profile_name):
    """`update_draws` for several rounds in a row, before they run (as MH-DDPG's helper thread
    gets them), gives bit-identical rounds to drawing round by round: the reference's Gumbel
    target and actor samples, and TD3's target smoothing with delayed actor steps."""
    profile = dataclasses.replace(PROFILES[profile_name], hidden_units=16, batch_size=32)
    groups = [
        ActorCriticGroup(
            num_agents=3,
            obs_dim=4,
            profile=profile,
            centralised=True,
            generator=torch.Generator().manual_seed(7),
        )
        for _ in range(2)
    ]
    g = torch.Generator().manual_seed(8)
    batches = [
        {
            "obs": torch.randn(32, 3, 4, generator=g),
            "action": torch.rand(32, 3, 5, generator=g),
            "reward": torch.randn(32, 3, generator=g),
            "next_obs": torch.randn(32, 3, 4, generator=g),
        }
        for _ in range(5)
    ]
    one_by_one, ahead = torch.Generator().manual_seed(9), torch.Generator().manual_seed(9)
    stats = [update_group(groups[0], batch, one_by_one) for batch in batches]
    draws = [update_draws(groups[1], 32, ahead, ahead=r) for r in range(len(batches))]
    assert any(d.actor is None for d in draws) == (profile.policy_delay > 1)
    stats_ahead = [update_group(groups[1], b, None, d) for b, d in zip(batches, draws, strict=True)]
    assert stats_ahead == stats
    for (name, a), b in zip(
        groups[0].state_dict().items(), groups[1].state_dict().values(), strict=True
    ):
        assert torch.equal(a, b), name
    assert torch.equal(torch.rand(4, generator=one_by_one), torch.rand(4, generator=ahead))


def adam_parameters(seed: int = 9) -> list[torch.nn.Parameter]:
    g = torch.Generator().manual_seed(seed)
    return [
        torch.nn.Parameter(torch.randn(3, 4, 5, generator=g)),
        torch.nn.Parameter(torch.randn(3, 4, 1, generator=g)),
    ]


def adam_steps(optimizers, params, count: int, seed: int) -> list[list[torch.Tensor]]:
    """`count` steps of each optimizer over its own copy of the parameters, the same gradients
    (returned, one list per step)."""
    g = torch.Generator().manual_seed(seed)
    steps = []
    for _ in range(count):
        grads = [torch.randn(p.shape, generator=g) for p in params[0]]
        for own in params:
            for p, grad in zip(own, grads, strict=True):
                p.grad = grad.clone()
        for optimizer in optimizers:
            optimizer.step()
        steps.append(grads)
    return steps


def test_the_learners_adam_is_torchs_fused_adam_with_adams_maths():
    """`make_adam` is torch's public Adam on the fused kernel; it steps as the plain
    (for-loop) Adam and as Adam's update written out here (betas 0.9, 0.999, eps 1e-8)."""
    from mh_mujoco.learn.nets import make_adam

    params = [adam_parameters() for _ in range(2)]
    start = [p.detach().clone() for p in params[0]]
    fused = make_adam(params[0], lr=1e-2)
    assert isinstance(fused, torch.optim.Adam) and fused.defaults["fused"] is True
    plain = torch.optim.Adam(params[1], lr=1e-2, foreach=False, fused=False)
    grads = adam_steps([fused, plain], params, 5, seed=1)
    for p, q in zip(*params, strict=True):
        torch.testing.assert_close(p, q)
    for index, value in enumerate(start):
        m, v, x = torch.zeros_like(value), torch.zeros_like(value), value.clone()
        for t, step in enumerate(grads, start=1):
            m = 0.9 * m + 0.1 * step[index]
            v = 0.999 * v + 0.001 * step[index] ** 2
            x = x - 1e-2 * (m / (1 - 0.9**t)) / ((v / (1 - 0.999**t)).sqrt() + 1e-8)
        torch.testing.assert_close(params[0][index].detach(), x)
        assert (params[0][index] - value).abs().max() > 1e-2  # it moved


def test_an_adam_state_restores_in_either_format():
    """A restored optimiser steps on exactly as the one it was saved from: from torch's
    state_dict, and from the former hand-written fused Adam's lists (older run dirs)."""
    from mh_mujoco.learn.nets import load_adam_state, make_adam

    trained = adam_parameters()
    optimizer = make_adam(trained, lr=1e-2)
    adam_steps([optimizer], [trained], 3, seed=2)
    # as read from checkpoints: tensors of their own (an optimiser steps its state in place)
    state, moments = (copy.deepcopy(optimizer.state_dict()) for _ in range(2))
    legacy = {
        "exp_avg": [moments["state"][i]["exp_avg"] for i in range(2)],
        "exp_avg_sq": [moments["state"][i]["exp_avg_sq"] for i in range(2)],
        "steps": [moments["state"][i]["step"] for i in range(2)],
        "lr": 1e-2,
    }
    copies = [[torch.nn.Parameter(p.detach().clone()) for p in trained] for _ in range(2)]
    restored = [make_adam(own, lr=5e-1) for own in copies]  # the state's lr wins
    load_adam_state(restored[0], state)
    load_adam_state(restored[1], legacy)
    adam_steps([optimizer, *restored], [trained, *copies], 2, seed=3)
    for p, q, r in zip(trained, *copies, strict=True):
        assert torch.equal(p, q) and torch.equal(p, r)
    with pytest.raises(ValueError, match="does not match"):
        load_adam_state(make_adam(adam_parameters()[:1], lr=1e-2), legacy)


def test_gaussian_exploration_is_noise_around_the_deterministic_action():
    group = small_group(True, exploration="gaussian", exploration_std=0.05)
    obs = torch.randn(4096, 2, 3, generator=torch.Generator().manual_seed(1))
    greedy = group.act(obs, explore=False, generator=None)
    sampled = group.act(obs, explore=True, generator=torch.Generator().manual_seed(2))
    assert sampled.shape == greedy.shape and ((sampled >= 0) & (sampled <= 1)).all()
    gap = sampled - greedy
    assert 0.03 < gap.std().item() < 0.06  # N(0, 0.05), a little less where clipped
    assert abs(gap.mean().item()) < 0.01
    gumbel = small_group(True).act(obs, explore=True, generator=torch.Generator().manual_seed(2))
    assert (gumbel - greedy).std().item() > 0.1  # the reference noise is much wider


def test_unknown_exploration_is_refused():
    with pytest.raises(ValueError, match="exploration must be one of gumbel, gaussian"):
        dataclasses.replace(PROFILES["paper"], exploration="ou")
