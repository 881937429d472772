"""Seeds stacked in one learner: S independent runs whose networks, optimisers and update
rounds are one batched computation (`--seeds`), each seed still its lone run.

A stacked group (`maddpg.ActorCriticGroup(seeds=S)`) holds every network with S x the members,
seed-major, so that each layer is one batched matmul for all seeds; `maddpg.update_seeds` and
`mhddpg.run_episodes` play and learn with it. Here: building it from S lone learners (their
initial weights drawn from each seed's own generator, or loaded from each seed's checkpoint),
and taking seed s's lone learner back out (its checkpoint, in a lone run's format, so that each
seed's run dir evaluates, exports and resumes as a lone run's).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from mh_mujoco.learn.maddpg import ActorCriticGroup
from mh_mujoco.learn.mhddpg import HierarchicalLearner
from mh_mujoco.learn.nets import load_adam_state


def _like(group: ActorCriticGroup, seeds: int) -> ActorCriticGroup:
    """An empty group of `group`'s shape for `seeds` seeds (its initial weights are
    overwritten: drawn from a generator of its own, the caller's streams stay untouched)."""
    return ActorCriticGroup(
        num_agents=group.num_agents,
        obs_dim=group.obs_dim,
        profile=group.profile,
        centralised=group.centralised,
        generator=torch.Generator().manual_seed(0),
        pooled_critic=group.pooled_critic,
        seeds=seeds,
    )


def _optimizers(group: ActorCriticGroup):
    return (
        (group.actor_optimizer, list(group.actor.parameters())),
        (group.critic_optimizer, _critic_parameters(group)),
    )


def _critic_parameters(group: ActorCriticGroup) -> list[torch.nn.Parameter]:
    params = list(group.critic.parameters())
    if group.critic2 is not None:
        params += list(group.critic2.parameters())
    return params


def stack_groups(groups: Sequence[ActorCriticGroup]) -> ActorCriticGroup:
    """One group of S = len(groups) seeds holding the lone groups' weights, targets, delay
    counts and optimiser states, seed s's rows its lone group's."""
    seeds = len(groups)
    stacked = _like(groups[0], seeds)
    states = [group.state_dict() for group in groups]
    stacked.load_state_dict(
        {
            name: torch.stack([s[name] for s in states])
            if tensor.dim() == 0
            else torch.cat([s[name] for s in states])
            for name, tensor in states[0].items()
        }
    )
    for index, (optimizer, params) in enumerate(_optimizers(stacked)):
        lone = [_optimizers(group)[index] for group in groups]
        for position, param in enumerate(params):
            state = optimizer.state[param]
            for seed, (lone_optimizer, lone_params) in enumerate(lone):
                moments = lone_optimizer.state.get(lone_params[position])
                if not moments:  # that seed's level has not stepped yet
                    continue
                state["step"][seed] = float(moments["step"])
                state["exp_avg"].view(seeds, -1)[seed] = moments["exp_avg"].flatten()
                state["exp_avg_sq"].view(seeds, -1)[seed] = moments["exp_avg_sq"].flatten()
    return stacked


def seed_group(stacked: ActorCriticGroup, seed: int) -> ActorCriticGroup:
    """Seed `seed`'s lone group (copies) of a stacked group."""
    lone = _like(stacked, 1)
    seeds = stacked.seeds
    lone.load_state_dict(
        {
            name: tensor.reshape(seeds, -1)[seed].reshape(lone_tensor.shape)
            for (name, tensor), lone_tensor in zip(
                stacked.state_dict().items(), lone.state_dict().values(), strict=True
            )
        }
    )
    for (optimizer, params), (lone_optimizer, lone_params) in zip(
        _optimizers(stacked), _optimizers(lone), strict=True
    ):
        state = {}
        for position, (param, lone_param) in enumerate(zip(params, lone_params, strict=True)):
            moments = optimizer.state[param]
            steps = float(moments["step"][seed])
            if steps == 0:
                continue
            state[position] = {
                "step": torch.tensor(steps),
                "exp_avg": moments["exp_avg"]
                .view(seeds, -1)[seed]
                .reshape(lone_param.shape)
                .clone(),
                "exp_avg_sq": moments["exp_avg_sq"]
                .view(seeds, -1)[seed]
                .reshape(lone_param.shape)
                .clone(),
            }
        groups = lone_optimizer.state_dict()["param_groups"]
        load_adam_state(lone_optimizer, {"state": state, "param_groups": groups})
    return lone


def stack_learners(
    learners: Sequence[HierarchicalLearner], threads: int = 1
) -> HierarchicalLearner:
    """One learner of S = len(learners) seeds (`threads`: `HierarchicalLearner`'s)."""
    first = learners[0]
    groups = [
        stack_groups([learner.groups[level] for learner in learners])
        for level in range(first.num_levels)
    ]
    return HierarchicalLearner(first.algo, groups, first.rays, threads)


def seed_learner(stacked: HierarchicalLearner, seed: int) -> HierarchicalLearner:
    """Seed `seed`'s lone learner (copies; no helper thread) of a stacked learner: its
    `training_state()` is what that seed's lone run would checkpoint."""
    if stacked.jobs:
        raise ValueError("the stacked learner has update rounds in flight; settle them first")
    groups = [seed_group(group, seed) for group in stacked.groups]
    return HierarchicalLearner(stacked.algo, groups, stacked.rays, threads=1)
