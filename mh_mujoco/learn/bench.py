"""Learner speed: the batched MADDPG update against a per-agent Python loop, and training speed.

`bench_learners()` returns
- `learner_updates_per_s`: full MADDPG update rounds per second (critic, actor, targets of all
  3 agents) on one minibatch of 1024, observations of 3 robots / 3 goals (D = 14), the `paper`
  networks, batched over agents, hand-written backward (`maddpg.update_group_fast`, the one
  the trainer uses);
- `autograd_learner_updates_per_s`: the same batched update through autograd
  (`maddpg.update_group`, the readable reference);
- `naive_learner_updates_per_s`: the same networks, batch and maths with one `nn.Module` (and
  one pair of Adam optimisers) per agent, updated in a Python loop;
- `learner_speedup`: their ratio;
- `train_env_steps_per_s`: real env steps per second (summed over B = 64 envs) of MH-DDPG
  training on spread_mid, collection and updates together (`paper` profile), after a warm-up
  that fills the replay buffers past `learning_starts`.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from mh_mujoco.learn.maddpg import (
    PROFILES,
    ActorCriticGroup,
    Profile,
    update_group,
    update_group_fast,
)
from mh_mujoco.learn.nets import gumbel_softmax

NUM_AGENTS = 3
OBS_DIM = 14  # 3 robots, 3 goals: 4 + 2 * 3 + 2 * 2
BATCH = 1024


class NaiveAgent:
    """One agent's actor, critic, targets and optimisers as separate nn.Modules."""

    def __init__(self, group: ActorCriticGroup, index: int) -> None:
        self.actor = group.actor.member_modules()[index]
        self.critic = group.critic.member_modules()[index]
        self.target_actor = group.target_actor.member_modules()[index].requires_grad_(False)
        self.target_critic = group.target_critic.member_modules()[index].requires_grad_(False)
        lr = group.profile.lr
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=lr)


def naive_update(
    agents: list[NaiveAgent],
    profile: Profile,
    batch: dict[str, torch.Tensor],
    generator: torch.Generator,
) -> None:
    """The MADDPG update of `update_group`, one agent at a time (centralised critics)."""
    obs, action, reward, next_obs = (
        batch["obs"],
        batch["action"],
        batch["reward"],
        batch["next_obs"],
    )
    obs_flat, next_flat = obs.flatten(1), next_obs.flatten(1)
    for i, agent in enumerate(agents):
        with torch.no_grad():
            next_action = torch.cat(
                [torch.softmax(a.target_actor(next_obs[:, j]), -1) for j, a in enumerate(agents)], 1
            )
            target = reward[:, i : i + 1] + profile.gamma * agent.target_critic(
                torch.cat((next_flat, next_action), 1)
            )
        q = agent.critic(torch.cat((obs_flat, action.flatten(1)), 1))
        critic_loss = (q - target).pow(2).mean()
        agent.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        agent.critic_optimizer.step()

        logits = agent.actor(obs[:, i])
        joint = action.clone()
        joint[:, i] = gumbel_softmax(logits, generator)
        q_pi = agent.critic(torch.cat((obs_flat, joint.flatten(1)), 1))
        actor_loss = -q_pi.mean() + profile.actor_logit_reg * logits.pow(2).mean()
        agent.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=list(agent.actor.parameters()))
        agent.actor_optimizer.step()
    with torch.no_grad():
        for agent in agents:
            for target_net, net in (
                (agent.target_actor, agent.actor),
                (agent.target_critic, agent.critic),
            ):
                for tp, p in zip(target_net.parameters(), net.parameters(), strict=True):
                    tp.lerp_(p, profile.tau)


def _random_batch(generator: torch.Generator) -> dict[str, torch.Tensor]:
    return {
        "obs": torch.randn(BATCH, NUM_AGENTS, OBS_DIM, generator=generator),
        "action": torch.softmax(torch.randn(BATCH, NUM_AGENTS, 5, generator=generator), -1),
        "reward": torch.randn(BATCH, NUM_AGENTS, generator=generator),
        "next_obs": torch.randn(BATCH, NUM_AGENTS, OBS_DIM, generator=generator),
    }


def _rate(function, seconds: float, warmup: int = 3) -> float:
    for _ in range(warmup):
        function()
    count, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        function()
        count += 1
    return count / elapsed


def update_rates(
    seconds: float = 2.0, profile: Profile = PROFILES["paper"], chunks: int = 5
) -> tuple[float, float, float]:
    """(batched, batched through autograd, naive) MADDPG update rounds per second, 3 agents,
    batch 1024.

    The three are timed in alternating chunks (`seconds` in all) and each figure is the median
    over its chunks, so that other load on the machine hits them alike."""
    generator = torch.Generator().manual_seed(0)
    group = ActorCriticGroup(
        num_agents=NUM_AGENTS,
        obs_dim=OBS_DIM,
        profile=profile,
        centralised=True,
        generator=generator,
    )
    naive = [NaiveAgent(group, i) for i in range(NUM_AGENTS)]
    batch = _random_batch(generator)
    steps = (
        lambda: update_group_fast(group, batch, generator),
        lambda: update_group(group, batch, generator),
        lambda: naive_update(naive, profile, batch, generator),
    )
    rates: list[list[float]] = [[] for _ in steps]
    for _ in range(chunks):
        for rate, step in zip(rates, steps, strict=True):
            rate.append(_rate(step, seconds / (chunks * len(steps))))
    fast, autograd, naive_rate = (float(np.median(r)) for r in rates)
    return fast, autograd, naive_rate


def train_rate(
    rounds: int = 3, warmup_rounds: int = 4, num_envs: int = 64, task: str = "spread_mid"
) -> float:
    """Real env steps per second of MH-DDPG training (collection + updates), `paper` profile."""
    from mh_mujoco.learn.trainer import Run
    from mh_mujoco.task import load_task

    spec = load_task(task)
    run = Run(spec, "mhddpg", PROFILES["paper"], seed=0, num_envs=num_envs)
    for _ in range(warmup_rounds):
        run.play_round()
    steps_before, start = run.learning.env_steps, time.perf_counter()
    for _ in range(rounds):
        run.play_round()
    return (run.learning.env_steps - steps_before) / (time.perf_counter() - start)


def bench_learners(quick: bool = False) -> dict:
    """The learner figures of `mh-mujoco bench` (see the module docstring)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        batched, autograd, naive = update_rates(seconds=0.5 if quick else 4.5)
        train_steps = train_rate(rounds=1 if quick else 4, warmup_rounds=4)
    finally:
        torch.set_num_threads(threads)
    return {
        "learner_updates_per_s": batched,
        "naive_learner_updates_per_s": naive,
        "autograd_learner_updates_per_s": autograd,
        "learner_speedup": batched / naive,
        "train_env_steps_per_s": train_steps,
        "learner_batch": BATCH,
        "learner_agents": NUM_AGENTS,
        "torch_threads": 1,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(bench_learners(), indent=2))
