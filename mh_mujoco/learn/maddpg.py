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
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn

from mh_mujoco.learn.nets import (
    BatchedMLP,
    PooledCritic,
    SeedAdam,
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
        pooled_critic: the critics pool the other robots (`nets.PooledCritic`; needs a shared,
            centralised group: `Profile.pooled_critic` says at which levels).
        seeds: S independent runs stacked (`stack_groups`): every network holds S x the members
            (seed-major) and every tensor of agents is `(S N, ...)`, seed s's agents at rows
            s N .. s N + N - 1; a minibatch is `(S, rows, N, ...)`. S = 1 is a lone run.
    """

    def __init__(
        self,
        *,
        num_agents: int,
        obs_dim: int,
        profile: Profile,
        centralised: bool,
        generator: torch.Generator | None = None,
        pooled_critic: bool = False,
        seeds: int = 1,
    ) -> None:
        super().__init__()
        if pooled_critic and not (centralised and profile.share_parameters):
            raise ValueError("a pooled critic needs a shared, centralised group")
        self.seeds = seeds
        self.pooled_critic = pooled_critic
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.profile = profile
        self.centralised = centralised
        self.shared = profile.share_parameters
        per_agent = obs_dim + ACTION_DIM
        critic_in = num_agents * per_agent if centralised else per_agent
        members = seeds * (1 if self.shared else num_agents)
        outputs = ACTION_DIM if profile.action_head == "softmax" else 2
        shape = dict(
            hidden_units=profile.hidden_units,
            hidden_layers=profile.hidden_layers,
            hidden_dtype=getattr(torch, profile.hidden_precision),
        )
        self.actor = BatchedMLP(members, obs_dim, outputs, generator=generator, **shape)

        def make_critic():
            if pooled_critic:
                return PooledCritic(
                    members, num_agents, obs_dim, ACTION_DIM, generator=generator, **shape
                )
            return BatchedMLP(members, critic_in, 1, generator=generator, **shape)

        self.critic = make_critic()
        self.target_actor = copy.deepcopy(self.actor).requires_grad_(False)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        critic_params = list(self.critic.parameters())
        self.critic2: BatchedMLP | PooledCritic | None = None
        if profile.twin_critics:
            self.critic2 = make_critic()
            self.target_critic2 = copy.deepcopy(self.critic2).requires_grad_(False)
            critic_params += list(self.critic2.parameters())
        if profile.policy_delay > 1:
            shape = () if seeds == 1 else (seeds,)  # one count per seed (`SeedAdam`'s why)
            self.register_buffer("critic_steps", torch.zeros(shape, dtype=torch.int64))
        # robot i's own-first order i, i+1, ..., i-1 (a shared centralised critic's input order)
        self.own_first = (torch.arange(num_agents)[:, None] + torch.arange(num_agents)) % (
            num_agents
        )
        # A shared centralised critic's inputs, folded (`folded_input`): feature f of robot
        # i's own-first view is row fold_rows[f, i] of the joint [o_1..o_N, a_1..a_N].
        d, a = obs_dim, ACTION_DIM
        slots = self.own_first.T  # (slot j, robot i) -> the robot in robot i's slot j
        obs_rows = (slots[:, None, :] * d + torch.arange(d)[None, :, None]).flatten(0, 1)
        action_rows = num_agents * d + slots[:, None, :] * a + torch.arange(a)[None, :, None]
        self.fold_rows = torch.cat((obs_rows, action_rows.flatten(0, 1))).flatten()
        # One Adam over the batched parameters == N independent Adams (Adam is elementwise).
        if seeds == 1:
            self.actor_optimizer = make_adam(self.actor.parameters(), lr=profile.lr)
            self.critic_optimizer = make_adam(critic_params, lr=profile.lr)
        else:
            self.actor_optimizer = SeedAdam(self.actor.parameters(), profile.lr, seeds)
            self.critic_optimizer = SeedAdam(critic_params, profile.lr, seeds)

    def run(self, net: BatchedMLP, x: torch.Tensor) -> torch.Tensor:
        """Evaluate a network of this group on per-agent inputs `(S N, in, R)` (or one input
        per seed `(S, in, R)`, `(in, R)` for S = 1, shared by its agents) -> `(S N, out, R)`.
        With shared parameters each seed's N agents' rows are folded into its member's
        minibatch and unfolded after."""
        if not self.shared:
            return net(x)
        if x.dim() == 2 or x.shape[0] != self.seeds * self.num_agents:
            raise ValueError("a shared-parameter group takes per-agent inputs (S N, in, R)")
        return self.unfold(net(self.fold(x)))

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

    def draw(self, sample, shape: tuple[int, ...], generator) -> torch.Tensor:
        """`sample(shape)` (torch.rand or torch.randn) from `generator`, or for S seeds one
        draw per seed from its own generator (`generator` a sequence of S), stacked `(S N,
        ...)`: seed s draws what its lone run would (`shape` is one seed's, `(N, ...)`)."""
        if self.seeds == 1:
            return sample(shape, generator=generator)
        return torch.cat([sample(shape, generator=g) for g in generator])

    @torch.no_grad()
    def act(self, obs: torch.Tensor, explore: bool, generator) -> torch.Tensor:
        """Actions of all agents. obs `(B, N, D)` -> `(B, N, 5)` in [0, 1]; for S seeds
        `(S, B, N, D)` -> `(S, B, N, 5)`, `generator` one per seed.

        explore=False: `policy_action` (deterministic); True: the profile's exploration (a
        Gumbel-softmax sample, or Gaussian noise on the softmax or on the tanh head's u)."""
        logits = self.logits(feature_major(obs))
        std = self.profile.exploration_std
        shape = (self.num_agents, logits.shape[1], logits.shape[2])  # one seed's draws
        if not explore:
            action = self.policy_action(logits)
        elif self.profile.action_head == "tanh":
            action = self.noisy_action(
                logits, std, None, None, self.draw(torch.randn, shape, generator)
            )
        elif self.profile.exploration == "gaussian":
            noise = self.draw(torch.randn, shape, generator)
            action = (torch.softmax(logits, dim=1) + std * noise).clamp(0.0, 1.0)
        else:
            uniform = self.draw(torch.rand, shape, generator)
            action = gumbel_softmax(logits, None, dim=1, uniform=uniform)
        action = action.permute(2, 0, 1)  # (B, S N, 5)
        if self.seeds == 1:
            return action
        return action.unflatten(1, (self.seeds, self.num_agents)).transpose(0, 1)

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
            x = self.folded_input(obs, action)
            if own is not None:  # robot i's slot 0 of the actions is its own
                start = self.num_agents * self.obs_dim
                own_rows = self.fold(own)
                x = torch.cat((x[:, :start], own_rows, x[:, start + ACTION_DIM :]), dim=1)
            return self.unfold(critic(x))
        elif own is None:
            x = self.critic_input(obs, action)
        else:
            x = self.critic_input_own_action(obs, action, own)
        return self.run(critic, x)

    def fold(self, x: torch.Tensor) -> torch.Tensor:
        """Per-agent rows `(S N, F, R)` -> each seed's member's minibatch `(S, F, N R)`, robot
        i's rows at columns i R .. i R + R - 1 (a shared-parameter group's layout)."""
        agents, (_, features, samples) = self.num_agents, x.shape
        folded = x.view(self.seeds, agents, features, samples).transpose(1, 2)
        return folded.reshape(self.seeds, features, agents * samples)

    def unfold(self, out: torch.Tensor) -> torch.Tensor:
        """Inverse of `fold`: `(S, F, N R)` -> `(S N, F, R)`."""
        samples = out.shape[2] // self.num_agents
        out = out.view(self.seeds, -1, self.num_agents, samples).transpose(1, 2)
        return out[0] if self.seeds == 1 else out.flatten(0, 1)

    def folded_input(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """A shared centralised critic's inputs for a joint action, folded: `(S, F, N R)`,
        column i R + r robot i's own-first view of row r (F = N D + N 5). obs `(S N, D, R)`,
        action `(S N, 5, R)`, neither needing a gradient (the actor's own action goes in after:
        `q_values`)."""
        samples = obs.shape[2]
        joint = torch.cat(
            (
                obs.reshape(self.seeds, -1, samples),
                action.reshape(self.seeds, -1, samples),
            ),
            dim=1,
        )
        # joint's rows of every seed as one list: a row gather along dim 0 is a memcpy per row.
        # Stored rows need no gradient; with grad mode on, index_select takes ~15x longer here.
        seed_rows = self.fold_rows + joint.shape[1] * torch.arange(self.seeds)[:, None]
        with torch.no_grad():
            rows = torch.index_select(joint.view(-1, samples), 0, seed_rows.flatten())
        return rows.view(self.seeds, -1, self.num_agents * samples)  # row f N + i of (F N, R)

    def critic_input(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Critic input for a joint action, feature-major.

        Args:
            obs: `(S N, D, R)`.
            action: `(S N, 5, R)`.

        Returns:
            centralised: `(N*D + N*5, R)`, shared by all critics (for S seeds `(S, N*D + N*5,
            R)`, one per seed); local: `(S N, D + 5, R)`.
        """
        if not self.centralised:
            return torch.cat((obs, action), dim=1)
        if self.seeds == 1:
            return torch.cat((obs.flatten(0, 1), action.flatten(0, 1)), dim=0)
        per_seed = (self.seeds, -1, obs.shape[2])
        return torch.cat((obs.reshape(per_seed), action.reshape(per_seed)), dim=1)

    def critic_input_own_action(
        self, obs: torch.Tensor, action: torch.Tensor, own: torch.Tensor
    ) -> torch.Tensor:
        """Critic input where agent i's action is replaced by `own[i]` in critic i's input.

        Args:
            obs: `(S N, D, R)`.
            action: `(S N, 5, R)` the (stored) actions of the other agents.
            own: `(S N, 5, R)` agent i's new action, for critic i.

        Returns:
            `(S N, in, R)`.
        """
        if not self.centralised:
            return torch.cat((obs, own), dim=1)
        n, per_seed = self.num_agents, (self.seeds, self.num_agents)
        eye = torch.eye(n, dtype=torch.bool).view(n, n, 1, 1)
        # (seed, critic, slot, 5, R)
        joint = torch.where(
            eye, own.unflatten(0, per_seed).unsqueeze(2), action.unflatten(0, per_seed).unsqueeze(1)
        )
        obs_flat = obs.unflatten(0, per_seed).flatten(1, 2).unsqueeze(1).expand(-1, n, -1, -1)
        return torch.cat((obs_flat, joint.flatten(2, 3)), dim=2).flatten(0, 1)


def tanh_action(u: torch.Tensor) -> torch.Tensor:
    """The tanh head's command u `(N, 2, S)` in [-1, 1]^2 as the env's 5 values `(N, 5, S)`:
    (0, max(-u_x, 0), max(u_x, 0), max(-u_y, 0), max(u_y, 0)), read back as exactly u."""
    x, y = u[:, 0:1], u[:, 1:2]
    return torch.cat((torch.zeros_like(x), (-x).relu(), x.relu(), (-y).relu(), y.relu()), dim=1)


def feature_major(x: torch.Tensor) -> torch.Tensor:
    """`(R, N, F)` -> contiguous `(N, F, R)`; S seeds' `(S, R, N, F)` -> `(S N, F, R)`."""
    if x.dim() == 3:
        return x.permute(1, 2, 0).contiguous()
    return x.permute(0, 2, 3, 1).flatten(0, 1).contiguous()


def agent_major_rewards(reward: torch.Tensor) -> torch.Tensor:
    """A minibatch's rewards `(R, N)` -> `(N, 1, R)`; S seeds' `(S, R, N)` -> `(S N, 1, R)`."""
    if reward.dim() == 2:
        return reward.T.unsqueeze(1)
    return reward.transpose(1, 2).flatten(0, 1).unsqueeze(1)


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
        return agent_major_rewards(batch["reward"]) + profile.gamma * next_q


def _target_noise(group: ActorCriticGroup, samples: int):
    """(sampler, one seed's shape) of `critic_targets`'s random numbers, or None."""
    profile = group.profile
    shape = (group.num_agents, group.actor.out_dim, samples)
    if profile.target_noise > 0:
        return torch.randn, shape
    if profile.sample_target_actions and profile.action_head == "softmax":
        return torch.rand, shape
    return None


def _actor_noise(group: ActorCriticGroup, samples: int):
    """(sampler, one seed's shape) of the actor loss's random numbers, or None."""
    if group.profile.actor_on_sample and group.profile.action_head == "softmax":
        return torch.rand, (group.num_agents, ACTION_DIM, samples)
    return None


def target_noise_draws(
    group: ActorCriticGroup, samples: int, generator: torch.Generator | None
) -> torch.Tensor | None:
    """The random numbers `critic_targets` draws for a minibatch of `samples` rows, `(N, out,
    S)` (standard normals for target smoothing, uniforms for Gumbel-sampled target actions), or
    None when the profile's target is deterministic. Drawn in one call for all rows: the same
    numbers `critic_targets` would draw from `generator` itself (S seeds: `generator` one per
    seed, `ActorCriticGroup.draw`)."""
    spec = _target_noise(group, samples)
    return None if spec is None else group.draw(*spec, generator)


def actor_noise_draws(
    group: ActorCriticGroup, samples: int, generator: torch.Generator | None
) -> torch.Tensor | None:
    """The uniforms of the Gumbel sample the actor loss evaluates the critic at, `(N, 5, S)`
    (`Profile.actor_on_sample`), or None when it evaluates the deterministic action."""
    spec = _actor_noise(group, samples)
    return None if spec is None else group.draw(*spec, generator)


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
    pre_activation = torch.baddbmm(base, own_weight.to(base.dtype), (own - action).to(base.dtype))
    return group.critic.after_first_layer(pre_activation)


def _own_action_parts(
    group: ActorCriticGroup, stored: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """First critic layer on the stored joint action `(S N, h, R)` (no grad) and each critic's
    weight columns of its own agent's action `(S N, h, 5)`."""
    weight = group.critic.weights[0]
    n, d = group.num_agents, group.obs_dim
    with torch.no_grad():
        base = group.critic.first_layer(stored)
    if group.centralised:
        start = n * d + ACTION_DIM * torch.arange(n)  # critic i's columns of agent i's action
    else:
        start = torch.full((n,), d)
    columns = (start[:, None] + torch.arange(ACTION_DIM)).repeat(group.seeds, 1)  # (S N, 5)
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


def _soft_update_targets(group: ActorCriticGroup) -> None:
    tau = group.profile.tau
    soft_update(group.target_actor, group.actor, tau)
    soft_update(group.target_critic, group.critic, tau)
    if group.critic2 is not None:
        soft_update(group.target_critic2, group.critic2, tau)


@dataclass(frozen=True)
class UpdateDraws:
    """The random numbers of one update round, drawn before it runs (`update_draws`)."""

    target: torch.Tensor | None
    """`target_noise_draws` of the round, or None."""
    actor: torch.Tensor | None
    """`actor_noise_draws` of the round (None also when TD3's delay skips its actor step)."""


def update_draws(
    group: ActorCriticGroup,
    samples: int,
    generator,
    ahead: int = 0,
    active: Sequence[bool] | None = None,
) -> UpdateDraws:
    """What `update_group` draws from `generator` for the update round `ahead` rounds after the
    next one of `group`, in the same order: drawing them for several rounds in a row, before
    the rounds run, gives the same numbers as drawing them round by round.

    S seeds (`update_seeds`): `generator` one per seed, each seed's draws its lone run's;
    `active` the seeds that take part in the round (default all): the others draw nothing,
    and get zeros."""
    profile = group.profile
    if group.seeds == 1:
        steps = 1 if profile.policy_delay == 1 else int(group.critic_steps) + ahead + 1
        target = target_noise_draws(group, samples, generator)
        actor = (
            actor_noise_draws(group, samples, generator)
            if steps % profile.policy_delay == 0
            else None
        )
        return UpdateDraws(target, actor)
    active = [True] * group.seeds if active is None else list(active)
    steps = [1] * group.seeds
    if profile.policy_delay > 1:
        steps = [int(count) + ahead + 1 for count in group.critic_steps]
    target_spec, actor_spec = _target_noise(group, samples), _actor_noise(group, samples)
    targets: list[torch.Tensor | None] = []
    actors: list[torch.Tensor | None] = []
    for seed_steps, seed_generator, takes_part in zip(steps, generator, active, strict=True):
        target = actor = None
        if takes_part:  # one seed's draws in its lone run's order: target, then actor
            if target_spec is not None:
                target = target_spec[0](target_spec[1], generator=seed_generator)
            if actor_spec is not None and seed_steps % profile.policy_delay == 0:
                actor = actor_spec[0](actor_spec[1], generator=seed_generator)
        targets.append(target)
        actors.append(actor)
    return UpdateDraws(_stack_draws(targets), _stack_draws(actors))


def _stack_draws(per_seed: list[torch.Tensor | None]) -> torch.Tensor | None:
    """Seeds' draws `(N, ...)` stacked `(S N, ...)`, zeros for a seed without (None when no
    seed has any)."""
    shape = next((draws.shape for draws in per_seed if draws is not None), None)
    if shape is None:
        return None
    return torch.cat([torch.zeros(shape) if draws is None else draws for draws in per_seed])


def _critic_step(group: ActorCriticGroup, batch, draws: UpdateDraws):
    """The critics' step of a round: their per-agent losses `(S N,)` (the first critic's,
    before the step) and Q of the stored actions `(S N, 1, R)`."""
    profile = group.profile
    target = critic_targets(group, batch, None, draws.target)
    obs, action = feature_major(batch["obs"]), feature_major(batch["action"])
    q = group.q_values(group.critic, obs, action)  # (S N, 1, R)
    # Sum over agents of each agent's mean loss: agent i's gradient is its own loss's gradient.
    critic_terms = (q - target).pow(2).mean(dim=(1, 2))
    critic_loss = critic_terms.sum()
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
    return critic_terms.detach(), q.detach(), obs, action


def _actor_step(group: ActorCriticGroup, obs, action, draws: UpdateDraws) -> torch.Tensor:
    """The actors' step of a round; their per-agent losses `(S N,)`."""
    profile = group.profile
    logits = group.logits(obs)  # (S N, 5 or 2, R)
    own = _policy_action(group, logits, draws.actor)
    if group.shared:
        q_pi = group.q_values(group.critic, obs, action, own)
    else:  # the same Q, with autograd through 5 of the first layer's inputs only
        q_pi = q_with_own_action(group, obs, action, own)
    actor_terms = -q_pi.mean(dim=(1, 2)) + profile.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))
    group.actor_optimizer.zero_grad(set_to_none=True)
    actor_params = list(group.actor.parameters())
    actor_terms.sum().backward(inputs=actor_params)
    if profile.grad_clip is not None:
        clip_grad_per_member(actor_params, profile.grad_clip)
    group.actor_optimizer.step()
    return actor_terms.detach()


def update_group(
    group: ActorCriticGroup,
    batch: dict[str, torch.Tensor],
    generator: torch.Generator | None,
    draws: UpdateDraws | None = None,
) -> dict[str, float]:
    """One update round of all N agents of a group on one minibatch (critic, actor, targets).

    Args:
        group: the level's actor-critics (a lone run's; S seeds: `update_seeds`).
        batch: `obs (R, N, D)`, `action (R, N, 5)`, `reward (R, N)`, `next_obs (R, N, D)`.
        generator: torch generator for the update's noise (the profile's target smoothing or
            Gumbel samples; the `paper` profile draws none), unless `draws` are given.
        draws: the round's random numbers, drawn beforehand (`update_draws`).

    Returns:
        `loss/critic` (mean over agents of each critic's MSE, before the step), `loss/actor`
        (mean over agents of -Q + the logit regulariser), `q/mean` (mean Q of stored actions).
    """
    if group.seeds != 1:
        raise ValueError("a seed-stacked group is updated by update_seeds")
    profile = group.profile
    if draws is None:
        draws = update_draws(group, batch["obs"].shape[0], generator)
    critic_terms, q, obs, action = _critic_step(group, batch, draws)
    n = group.num_agents
    stats = {"loss/critic": critic_terms.sum().item() / n, "q/mean": q.mean().item()}
    if profile.policy_delay > 1:
        group.critic_steps += 1
        if int(group.critic_steps) % profile.policy_delay:  # TD3: no actor step this time
            return stats
    actor_terms = _actor_step(group, obs, action, draws)
    _soft_update_targets(group)
    return {**stats, "loss/actor": actor_terms.sum().item() / n}


def update_seeds(
    group: ActorCriticGroup,
    batch: dict[str, torch.Tensor],
    draws: UpdateDraws,
    active: Sequence[bool] | None = None,
) -> list[dict[str, float]]:
    """One update round of a seed-stacked group (`ActorCriticGroup(seeds=S)`): for each seed
    what `update_group` does to its lone run's group, all seeds in the same batched ops.

    Args:
        group: S seeds' actor-critics.
        batch: `obs (S, R, N, D)`, `action (S, R, N, 5)`, `reward (S, R, N)`, `next_obs (S, R,
            N, D)`: each seed's minibatch from its own buffer.
        draws: `update_draws` for the S seeds.
        active: the seeds whose round this is (default all). The others' rows of the batch
            are any valid rows; their networks, optimisers and counts come out as they went
            in. (Seeds can start learning a step apart: their buffers fill with different
            numbers of hindsight rows.)

    Returns:
        Each seed's `update_group` stats (an inactive seed's are empty).
    """
    seeds, n = group.seeds, group.num_agents
    active = [True] * seeds if active is None else list(active)
    resting = [seed for seed in range(seeds) if not active[seed]]
    kept = _seed_rows(
        _seed_tensors(group, "critic") + _seed_tensors(group, "actor"), seeds, resting
    )
    critic_terms, q, obs, action = _critic_step(group, batch, draws)
    critic_loss = (critic_terms.view(seeds, n).sum(1) / n).tolist()
    q_mean = q.view(seeds, -1).mean(1).tolist()
    stats = [
        {"loss/critic": loss, "q/mean": value} if takes_part else {}
        for loss, value, takes_part in zip(critic_loss, q_mean, active, strict=True)
    ]
    due = list(active)
    if group.profile.policy_delay > 1:
        group.critic_steps += 1
        due = [
            d and not int(c) % group.profile.policy_delay
            for d, c in zip(active, group.critic_steps, strict=True)
        ]
    if any(due):  # TD3's delay: seeds whose actor is not due keep their actor and targets
        waiting = [seed for seed in range(seeds) if active[seed] and not due[seed]]
        actor_kept = _seed_rows(_seed_tensors(group, "actor"), seeds, waiting)
        actor_terms = _actor_step(group, obs, action, draws)
        _soft_update_targets(group)
        _restore_rows(actor_kept)
        actor_loss = (actor_terms.view(seeds, n).sum(1) / n).tolist()
        for seed in range(seeds):
            if due[seed]:
                stats[seed]["loss/actor"] = actor_loss[seed]
    _restore_rows(kept)
    return stats


def _seed_tensors(group: ActorCriticGroup, part: str) -> list[torch.Tensor]:
    """The state of a stacked group's critics ("critic": critics, their optimiser, the delay
    count) or of its actor ("actor": actor, its optimiser, every target network); each tensor's
    leading dimension is S runs of one seed's rows."""
    if part == "critic":
        nets = [group.critic] + ([group.critic2] if group.critic2 is not None else [])
        optimizer = group.critic_optimizer
        extra = [group.critic_steps] if group.profile.policy_delay > 1 else []
    else:
        nets = [group.actor, group.target_actor, group.target_critic]
        if group.critic2 is not None:
            nets.append(group.target_critic2)
        optimizer = group.actor_optimizer
        extra = []
    tensors = [p.data for net in nets for p in net.parameters()]
    for state in optimizer.state.values():
        tensors += [state["step"], state["exp_avg"], state["exp_avg_sq"]]
    return tensors + extra


def _seed_rows(tensors: list[torch.Tensor], seeds: int, chosen: list[int]):
    """Copies of the rows of seeds `chosen` (of `seeds`) of stacked tensors, for
    `_restore_rows`."""
    if not chosen:
        return []
    index = torch.tensor(chosen)
    return [(tensor, index, tensor.view(seeds, -1)[index].clone()) for tensor in tensors]


def _restore_rows(kept) -> None:
    """Write rows kept by `_seed_rows` back."""
    for tensor, index, rows in kept:
        tensor.view(-1, rows.shape[1])[index] = rows


def make_maddpg(
    *,
    num_agents: int,
    obs_dim: int,
    profile: Profile,
    generator: torch.Generator | None,
    pooled_critic: bool = False,
) -> ActorCriticGroup:
    """MADDPG's single group: centralised critics (`pooled_critic`: `nets.PooledCritic`)."""
    return ActorCriticGroup(
        num_agents=num_agents,
        obs_dim=obs_dim,
        profile=profile,
        centralised=True,
        generator=generator,
        pooled_critic=pooled_critic,
    )
