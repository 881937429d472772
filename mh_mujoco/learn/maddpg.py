"""MADDPG (Lowe et al. 2017): N actors with decentralised inputs, N centralised critics.

This module holds the actor-critic group that all three algorithms are built from, and its
update. A group is the N agents of one level; their actors and critics are batched networks
(`nets.BatchedMLP`), so one update of all N agents is a handful of batched ops.

- MADDPG: one group whose critic i sees all observations and all actions
  `Q_i(o_1..o_N, a_1..a_N)` (centralised).
- DDPG (`ddpg.py`): the same group with local critics `Q_i(o_i, a_i)`, as the MADDPG reference
  code's `local_q_func` option.
- MH-DDPG (`mhddpg.py`): one centralised group per level.

Exploration is Gumbel-softmax as in the MADDPG reference code (see `nets`); the actor loss
evaluates the critic at a Gumbel-softmax sample (the reference, `maddpg-reference`) or at the
deterministic action softmax(logits) (Algorithm 1 line 23, the `paper` profile). The critic target is `y_i = r_i + gamma * Q'_i(x', a'_1..a'_N)` with
`a'_j = pi'_j(o'_j)`; bootstrapping never stops at the time limit (done = False throughout).

The update, `update_group`, runs through autograd with torch's fused Adam (`nets.make_adam`).
Within an update round all N agents share one minibatch; the critic is stepped first, then the
actor against the updated critic, then the targets (the MADDPG reference order). Its random
numbers can be drawn before it runs (`update_draws`), which lets MH-DDPG run the upper levels'
rounds on a helper thread with the same result (`mhddpg`). A hand-written backward beside
autograd was removed: it was 1-10 % faster for the paper's networks and the 2 x 128 ones, and
did not implement twin critics, the tanh head or sharing (docs/BENCHMARKS.md, "Training
throughput"; the benchmark script is in commit 3bf4351).

The hyper-parameter profiles live in `learn/profiles.py` (`Profile`, `PROFILES`; re-exported here).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from torch import nn

from mh_mujoco.learn.nets import (
    BatchedMLP,
    clip_grad_per_member,
    gumbel_softmax,
    make_adam,
    soft_update,
)
from mh_mujoco.learn.profiles import EXPLORATIONS, PROFILES, Profile  # noqa: F401 (re-exported)

ACTION_DIM = 5


class ActorCriticGroup(nn.Module):
    """The N actor-critic pairs of one level, as batched networks, with targets and optimisers.

    Args:
        num_agents: N.
        obs_dim: D, the level's observation size.
        profile: hyper-parameters.
        centralised: critics see all observations and actions (MADDPG) or only their own (DDPG).
        generator: torch generator for the initial weights.
    """

    def __init__(
        self,
        *,
        num_agents: int,
        obs_dim: int,
        profile: Profile,
        centralised: bool,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.profile = profile
        self.centralised = centralised
        self.shared = profile.share_parameters
        per_agent = obs_dim + ACTION_DIM
        critic_in = num_agents * per_agent if centralised else per_agent
        members = 1 if self.shared else num_agents
        outputs = ACTION_DIM if profile.action_head == "softmax" else 2
        shape = dict(hidden_units=profile.hidden_units, hidden_layers=profile.hidden_layers)
        self.actor = BatchedMLP(members, obs_dim, outputs, generator=generator, **shape)
        self.critic = BatchedMLP(members, critic_in, 1, generator=generator, **shape)
        self.target_actor = copy.deepcopy(self.actor).requires_grad_(False)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        critic_params = list(self.critic.parameters())
        self.critic2: BatchedMLP | None = None
        if profile.twin_critics:
            self.critic2 = BatchedMLP(members, critic_in, 1, generator=generator, **shape)
            self.target_critic2 = copy.deepcopy(self.critic2).requires_grad_(False)
            critic_params += list(self.critic2.parameters())
        if profile.policy_delay > 1:
            self.register_buffer("critic_steps", torch.zeros((), dtype=torch.int64))
        # robot i's own-first order i, i+1, ..., i-1 (a shared centralised critic's input order)
        self.own_first = (torch.arange(num_agents)[:, None] + torch.arange(num_agents)) % (
            num_agents
        )
        # One Adam over the batched parameters == N independent Adams (Adam is elementwise).
        self.actor_optimizer = make_adam(self.actor.parameters(), lr=profile.lr)
        self.critic_optimizer = make_adam(critic_params, lr=profile.lr)

    def run(self, net: BatchedMLP, x: torch.Tensor) -> torch.Tensor:
        """Evaluate a network of this group on per-agent inputs `(N, in, S)` (or one input
        `(in, S)` shared by all agents) -> `(N, out, S)`. With shared parameters the N agents'
        rows are folded into one member's minibatch and unfolded after."""
        if not self.shared:
            return net(x)
        if x.dim() == 2:
            raise ValueError("a shared-parameter group takes per-agent inputs (N, in, S)")
        agents, features, samples = x.shape
        out = net(x.transpose(0, 1).reshape(1, features, agents * samples))
        return out.view(-1, agents, samples).transpose(0, 1)

    def logits(self, obs: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Actor outputs, feature-major: obs `(N, D, S)` -> `(N, 5, S)` logits (softmax head)
        or `(N, 2, S)` pre-tanh values (tanh head)."""
        return self.run(self.target_actor if target else self.actor, obs)

    def policy_action(self, logits: torch.Tensor) -> torch.Tensor:
        """The deterministic action `(N, 5, S)` of actor outputs."""
        if self.profile.action_head == "tanh":
            return tanh_action(torch.tanh(logits))
        return torch.softmax(logits, dim=1)

    def noisy_action(
        self,
        logits: torch.Tensor,
        std: float,
        clip: float | None,
        generator,
        normal: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The tanh head's action with N(0, std) (clipped to +-clip) on u, `(N, 5, S)`; the
        standard normals `normal` (shaped as logits) or drawn from `generator`."""
        if normal is None:
            normal = torch.randn(logits.shape, generator=generator, dtype=logits.dtype)
        noise = std * normal
        if clip is not None:
            noise = noise.clamp(-clip, clip)
        return tanh_action((torch.tanh(logits) + noise).clamp(-1.0, 1.0))

    @torch.no_grad()
    def act(
        self, obs: torch.Tensor, explore: bool, generator: torch.Generator | None
    ) -> torch.Tensor:
        """Actions of all agents. obs `(B, N, D)` -> `(B, N, 5)` in [0, 1].

        explore=False: `policy_action` (deterministic); True: the profile's exploration (a
        Gumbel-softmax sample, or Gaussian noise on the softmax or on the tanh head's u)."""
        logits = self.logits(feature_major(obs))
        std = self.profile.exploration_std
        if not explore:
            action = self.policy_action(logits)
        elif self.profile.action_head == "tanh":
            action = self.noisy_action(logits, std, None, generator)
        elif self.profile.exploration == "gaussian":
            noise = torch.randn(logits.shape, generator=generator, dtype=logits.dtype)
            action = (torch.softmax(logits, dim=1) + std * noise).clamp(0.0, 1.0)
        else:
            action = gumbel_softmax(logits, generator, dim=1)
        return action.permute(2, 0, 1)

    def q_values(
        self,
        critic: BatchedMLP,
        obs: torch.Tensor,
        action: torch.Tensor,
        own: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """`Q_i(x, a)` of every critic i, `(N, 1, S)`, with agent i's action replaced by
        `own[i]` in critic i's input when `own` `(N, 5, S)` is given. obs `(N, D, S)`, action
        `(N, 5, S)`."""
        if not self.centralised:
            x = torch.cat((obs, action if own is None else own), dim=1)
        elif self.shared:
            actions = action[self.own_first]  # (N, N, 5, S): agent i's view, own first
            if own is not None:
                actions = torch.cat((own.unsqueeze(1), actions[:, 1:]), dim=1)
            x = torch.cat((obs[self.own_first].flatten(1, 2), actions.flatten(1, 2)), dim=1)
        elif own is None:
            x = self.critic_input(obs, action)
        else:
            x = self.critic_input_own_action(obs, action, own)
        return self.run(critic, x)

    def critic_input(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Critic input for a joint action, feature-major.

        Args:
            obs: `(N, D, S)`.
            action: `(N, 5, S)`.

        Returns:
            centralised: `(N*D + N*5, S)`, shared by all critics; local: `(N, D + 5, S)`.
        """
        if self.centralised:
            return torch.cat((obs.flatten(0, 1), action.flatten(0, 1)), dim=0)
        return torch.cat((obs, action), dim=1)

    def critic_input_own_action(
        self, obs: torch.Tensor, action: torch.Tensor, own: torch.Tensor
    ) -> torch.Tensor:
        """Critic input where agent i's action is replaced by `own[i]` in critic i's input.

        Args:
            obs: `(N, D, S)`.
            action: `(N, 5, S)` the (stored) actions of the other agents.
            own: `(N, 5, S)` agent i's new action, for critic i.

        Returns:
            `(N, in, S)`.
        """
        if not self.centralised:
            return torch.cat((obs, own), dim=1)
        n = own.shape[0]
        eye = torch.eye(n, dtype=torch.bool).view(n, n, 1, 1)
        joint = torch.where(eye, own.unsqueeze(1), action.unsqueeze(0))  # (critic, slot, 5, S)
        obs_flat = obs.flatten(0, 1).unsqueeze(0).expand(n, -1, -1)
        return torch.cat((obs_flat, joint.flatten(1, 2)), dim=1)


def tanh_action(u: torch.Tensor) -> torch.Tensor:
    """The tanh head's command u `(N, 2, S)` in [-1, 1]^2 as the env's 5 values `(N, 5, S)`:
    (0, max(-u_x, 0), max(u_x, 0), max(-u_y, 0), max(u_y, 0)), read back as exactly u."""
    x, y = u[:, 0:1], u[:, 1:2]
    return torch.cat((torch.zeros_like(x), (-x).relu(), x.relu(), (-y).relu(), y.relu()), dim=1)


def feature_major(x: torch.Tensor) -> torch.Tensor:
    """`(S, N, F)` -> contiguous `(N, F, S)`."""
    return x.permute(1, 2, 0).contiguous()


def critic_targets(
    group: ActorCriticGroup,
    batch: dict[str, torch.Tensor],
    generator: torch.Generator | None,
    noise: torch.Tensor | None = None,
) -> torch.Tensor:
    """`y_i = r_i + gamma * Q'_i(x', pi'_1(o'_1), .., pi'_N(o'_N))`, `(N, 1, S)`, no grad.

    `batch` is `update_group`'s (row-major, as sampled). `noise`: the target policy's random
    draws `target_noise_draws` made for these rows (else drawn here from `generator`)."""
    profile = group.profile
    with torch.no_grad():
        next_obs = feature_major(batch["next_obs"])
        next_logits = group.logits(next_obs, target=True)
        if profile.target_noise > 0:
            next_action = group.noisy_action(
                next_logits, profile.target_noise, profile.target_noise_clip, generator, noise
            )
        elif profile.sample_target_actions and profile.action_head == "softmax":
            next_action = gumbel_softmax(next_logits, generator, dim=1, uniform=noise)
        else:
            next_action = group.policy_action(next_logits)
        next_q = group.q_values(group.target_critic, next_obs, next_action)
        if group.critic2 is not None:
            twin = group.q_values(group.target_critic2, next_obs, next_action)
            next_q = torch.minimum(next_q, twin)
        return batch["reward"].T.unsqueeze(1) + profile.gamma * next_q


def target_noise_draws(
    group: ActorCriticGroup, samples: int, generator: torch.Generator | None
) -> torch.Tensor | None:
    """The random numbers `critic_targets` draws for a minibatch of `samples` rows, `(N, out,
    S)` (standard normals for target smoothing, uniforms for Gumbel-sampled target actions), or
    None when the profile's target is deterministic. Drawn in one call for all rows: the same
    numbers `critic_targets` would draw from `generator` itself."""
    profile = group.profile
    shape = (group.num_agents, group.actor.out_dim, samples)
    if profile.target_noise > 0:
        return torch.randn(shape, generator=generator)
    if profile.sample_target_actions and profile.action_head == "softmax":
        return torch.rand(shape, generator=generator)
    return None


def actor_noise_draws(
    group: ActorCriticGroup, samples: int, generator: torch.Generator | None
) -> torch.Tensor | None:
    """The uniforms of the Gumbel sample the actor loss evaluates the critic at, `(N, 5, S)`
    (`Profile.actor_on_sample`), or None when it evaluates the deterministic action."""
    if group.profile.actor_on_sample and group.profile.action_head == "softmax":
        return torch.rand((group.num_agents, ACTION_DIM, samples), generator=generator)
    return None


def q_with_own_action(
    group: ActorCriticGroup,
    obs: torch.Tensor,
    action: torch.Tensor,
    own: torch.Tensor,
    stored: torch.Tensor | None = None,
) -> torch.Tensor:
    """`Q_i(x, a_1, .., own_i, .., a_N)` for every critic i, differentiable in `own` only.

    Same value as `critic(critic_input_own_action(obs, action, own))`, computed as the first
    layer on the stored joint action (one GEMM, no gradient) plus the own-action columns times
    `(own_i - a_i)`: the backward pass then only runs through 5 of the first layer's inputs.

    Args:
        obs: `(N, D, S)`.
        action: `(N, 5, S)` stored actions.
        own: `(N, 5, S)` agent i's new action, for critic i.
        stored: `critic_input(obs, action)` when the caller has it already.

    Returns:
        `(N, 1, S)`.
    """
    if stored is None:
        stored = group.critic_input(obs, action)
    base, own_weight = _own_action_parts(group, stored)
    pre_activation = torch.baddbmm(base, own_weight, own - action)
    return group.critic.after_first_layer(pre_activation)


def _own_action_parts(
    group: ActorCriticGroup, stored: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """First critic layer on the stored joint action `(N, h, S)` (no grad) and each critic's
    weight columns of its own agent's action `(N, h, 5)`."""
    weight, bias = group.critic.weights[0], group.critic.biases[0]
    n, d = group.num_agents, group.obs_dim
    with torch.no_grad():
        if stored.dim() == 2:
            members, hidden, fan_in = weight.shape
            flat = torch.addmm(bias.reshape(-1, 1), weight.reshape(-1, fan_in), stored)
            base = flat.view(members, hidden, -1)
        else:
            base = torch.baddbmm(bias, weight, stored)
    if group.centralised:
        start = n * d + ACTION_DIM * torch.arange(n)  # critic i's columns of agent i's action
    else:
        start = torch.full((n,), d)
    columns = start[:, None] + torch.arange(ACTION_DIM)  # (N, 5)
    own_weight = torch.take_along_dim(weight, columns[:, None, :], dim=2)  # (N, hidden, 5)
    return base, own_weight


def _policy_action(
    group: ActorCriticGroup, logits: torch.Tensor, uniform: torch.Tensor | None
) -> torch.Tensor:
    """The action the actor loss evaluates the critic at, `(N, 5, S)`: a Gumbel-softmax sample
    with the given uniforms (`Profile.actor_on_sample`, `actor_noise_draws`) or softmax(logits),
    or the tanh head's action."""
    if uniform is not None:
        return gumbel_softmax(logits, None, dim=1, uniform=uniform)
    return group.policy_action(logits)


def _finish_update(group, profile, critic_loss, actor_loss, q) -> dict[str, float]:
    """Soft-update the targets and report the update's scalars (per agent)."""
    soft_update(group.target_actor, group.actor, profile.tau)
    soft_update(group.target_critic, group.critic, profile.tau)
    if group.critic2 is not None:
        soft_update(group.target_critic2, group.critic2, profile.tau)
    n = group.num_agents
    return {
        "loss/critic": critic_loss / n,
        "loss/actor": actor_loss / n,
        "q/mean": q,
    }


@dataclass(frozen=True)
class UpdateDraws:
    """The random numbers of one update round, drawn before it runs (`update_draws`)."""

    target: torch.Tensor | None
    """`target_noise_draws` of the round, or None."""
    actor: torch.Tensor | None
    """`actor_noise_draws` of the round (None also when TD3's delay skips its actor step)."""


def update_draws(
    group: ActorCriticGroup, samples: int, generator: torch.Generator | None, ahead: int = 0
) -> UpdateDraws:
    """What `update_group` draws from `generator` for the update round `ahead` rounds after the
    next one of `group`, in the same order: drawing them for several rounds in a row, before
    the rounds run, gives the same numbers as drawing them round by round."""
    profile = group.profile
    steps = 1 if profile.policy_delay == 1 else int(group.critic_steps) + ahead + 1
    target = target_noise_draws(group, samples, generator)
    actor = (
        actor_noise_draws(group, samples, generator) if steps % profile.policy_delay == 0 else None
    )
    return UpdateDraws(target, actor)


def update_group(
    group: ActorCriticGroup,
    batch: dict[str, torch.Tensor],
    generator: torch.Generator | None,
    draws: UpdateDraws | None = None,
) -> dict[str, float]:
    """One update round of all N agents of a group on one minibatch (critic, actor, targets).

    Args:
        group: the level's actor-critics.
        batch: `obs (S, N, D)`, `action (S, N, 5)`, `reward (S, N)`, `next_obs (S, N, D)`.
        generator: torch generator for the update's noise (the profile's target smoothing or
            Gumbel samples; the `paper` profile draws none), unless `draws` are given.
        draws: the round's random numbers, drawn beforehand (`update_draws`).

    Returns:
        `loss/critic` (mean over agents of each critic's MSE, before the step), `loss/actor`
        (mean over agents of -Q + the logit regulariser), `q/mean` (mean Q of stored actions).
    """
    profile = group.profile
    if draws is None:
        draws = update_draws(group, batch["obs"].shape[0], generator)
    target = critic_targets(group, batch, None, draws.target)
    obs, action = feature_major(batch["obs"]), feature_major(batch["action"])
    q = group.q_values(group.critic, obs, action)  # (N, 1, S)
    # Sum over agents of each agent's mean loss: agent i's gradient is its own loss's gradient.
    critic_loss = (q - target).pow(2).mean(dim=(1, 2)).sum()
    critic_params = list(group.critic.parameters())
    loss = critic_loss  # the reported loss stays the first critic's
    if group.critic2 is not None:
        twin = group.q_values(group.critic2, obs, action)
        loss = critic_loss + (twin - target).pow(2).mean(dim=(1, 2)).sum()
        critic_params += list(group.critic2.parameters())
    group.critic_optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if profile.grad_clip is not None:
        clip_grad_per_member(critic_params, profile.grad_clip)
    group.critic_optimizer.step()
    if profile.policy_delay > 1:
        group.critic_steps += 1
        if int(group.critic_steps) % profile.policy_delay:  # TD3: no actor step this time
            n = group.num_agents
            return {"loss/critic": critic_loss.item() / n, "q/mean": q.mean().item()}

    logits = group.logits(obs)  # (N, 5 or 2, S)
    own = _policy_action(group, logits, draws.actor)
    if group.shared:
        q_pi = group.q_values(group.critic, obs, action, own)
    else:  # the same Q, with autograd through 5 of the first layer's inputs only
        q_pi = q_with_own_action(group, obs, action, own)
    actor_loss = (
        -q_pi.mean(dim=(1, 2)) + profile.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))
    ).sum()
    group.actor_optimizer.zero_grad(set_to_none=True)
    actor_params = list(group.actor.parameters())
    actor_loss.backward(inputs=actor_params)
    if profile.grad_clip is not None:
        clip_grad_per_member(actor_params, profile.grad_clip)
    group.actor_optimizer.step()
    return _finish_update(group, profile, critic_loss.item(), actor_loss.item(), q.mean().item())


def make_maddpg(
    *, num_agents: int, obs_dim: int, profile: Profile, generator: torch.Generator | None
) -> ActorCriticGroup:
    """MADDPG's single group: centralised critics."""
    return ActorCriticGroup(
        num_agents=num_agents,
        obs_dim=obs_dim,
        profile=profile,
        centralised=True,
        generator=generator,
    )
