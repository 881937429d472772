"""DDPG baseline: N independent actor-critics on one replay, each critic `Q_i(o_i, a_i)`.

The same group and update as MADDPG (`maddpg.ActorCriticGroup`, `maddpg.update_group`) with
local critics, which is how the MADDPG reference code runs DDPG (`local_q_func=True`). The N
agents still share one replay buffer of joint transitions and one minibatch per update round;
each critic only reads its own agent's columns, so the agents learn independently.
"""

from __future__ import annotations

import torch

from mh_mujoco.learn.maddpg import ActorCriticGroup, Profile, update_group

__all__ = ["make_ddpg", "update_group"]


def make_ddpg(
    *, num_agents: int, obs_dim: int, profile: Profile, generator: torch.Generator | None
) -> ActorCriticGroup:
    """DDPG's single group: local (per-agent) critics."""
    return ActorCriticGroup(
        num_agents=num_agents,
        obs_dim=obs_dim,
        profile=profile,
        centralised=False,
        generator=generator,
    )
