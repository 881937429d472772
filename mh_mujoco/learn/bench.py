"""Learner speed: the batched MADDPG update against a per-agent Python loop, and training speed.

`bench_learners()` returns
- `learner_updates_per_s`: full MADDPG update rounds per second (critic, actor, targets of all
  3 agents) on one minibatch of 1024, observations of 3 robots / 3 goals (D = 14), the `paper`
  networks, batched over agents (`maddpg.update_group`, the trainer's update);
- `naive_learner_updates_per_s`: the same networks, batch and maths (`naive_update`: the
  profile's actor loss, critic target and clipping, the same random numbers) with one
  `nn.Module` (and one pair of Adam optimisers) per agent, updated in a Python loop;
- `learner_speedup`: their ratio;
- `train_env_steps_per_s`: real env steps per second (summed over B = 64 envs) of MH-DDPG
  training on spread_mid, collection and updates together, `paper` profile, as the trainer
  runs it (`TrainConfig.learner_threads` 2: the upper level's rounds on a helper thread),
  after a warm-up that fills the replay buffers past `learning_starts`; the same figure is
  `train_env_steps_per_s_mhddpg_paper`;
- `train_env_steps_per_s_mhddpg_paper_1_thread`: the same training on one thread;
- `train_env_steps_per_s_maddpg_paper`: MADDPG (the flat task, one level: one thread) the same
  way. The training runs are timed in alternating rounds, so that load hits them alike;
- `recipe_train_env_steps_per_s`: one seed of the high configuration (recipe
  `high_nearest_path`: spread_high_nearest_path, the strong profile, as the trainer runs it);
- `seeds_3_over_1`: the wall time of a round of 3 seeds of it batched (`train --seeds 0,1,2`,
  `run.SeedRuns`) over that of the lone seed's round, the same episodes per seed (below 3:
  batching pays); `seeds_3_over_1_bfloat16` the same with `hidden_precision=bfloat16` in the
  batched run, over the float32 lone seed; `recipe_rounds`: the timed rounds of each. Their
  rounds alternate as above, after warm-up rounds that start every level's learning. Quick mode
  (the tests) plays B = 16 with `learning_starts` 256.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from mh_mujoco.learn.maddpg import ACTION_DIM, PROFILES, ActorCriticGroup, Profile, update_group
from mh_mujoco.learn.nets import GUMBEL_EPS

NUM_AGENTS = 3
OBS_DIM = 14  # 3 robots, 3 goals: 4 + 2 * 3 + 2 * 2
BATCH = 1024


class NaiveAgent:
    """One agent's actor, critic, targets and optimisers as separate nn.Modules."""

    def __init__(self, group: ActorCriticGroup, index: int) -> None:
        self.index = index
        self.centralised = group.centralised
        self.actor = group.actor.member_modules()[index]
        self.critic = group.critic.member_modules()[index]
        self.target_actor = group.target_actor.member_modules()[index].requires_grad_(False)
        self.target_critic = group.target_critic.member_modules()[index].requires_grad_(False)
        lr = group.profile.lr
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=lr)

    def critic_input(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """This agent's critic input `(S, in)` for a joint action: all observations and actions
        (centralised, MADDPG) or its own (local, DDPG). obs `(S, N, D)`, action `(S, N, 5)`."""
        if self.centralised:
            return torch.cat((obs.flatten(1), action.flatten(1)), 1)
        return torch.cat((obs[:, self.index], action[:, self.index]), 1)


def _gumbel_softmax(logits: torch.Tensor, uniform: torch.Tensor) -> torch.Tensor:
    """`nets.gumbel_softmax` of logits `(S, 5)` with its uniform draws given, `(S, 5)`."""
    noise = -torch.log(-torch.log(uniform + GUMBEL_EPS) + GUMBEL_EPS)
    return torch.softmax(logits + noise, -1)


def _uniform_draws(
    generator: torch.Generator | None, num_agents: int, samples: int
) -> torch.Tensor:
    """The Gumbel noise's uniform draws of one sampled action of all agents, in the batched
    update's order (`(N, 5, S)`, one `torch.rand`), as `(N, S, 5)`: the same random numbers."""
    return torch.rand((num_agents, ACTION_DIM, samples), generator=generator).transpose(1, 2)


def naive_update(
    agents: list[NaiveAgent],
    profile: Profile,
    batch: dict[str, torch.Tensor],
    generator: torch.Generator | None,
) -> None:
    """The update of `maddpg.update_group`, one agent at a time: the same maths for every
    profile (critic target at the target policy's deterministic action or a Gumbel sample,
    `sample_target_actions`; actor loss at softmax(logits) or a Gumbel sample,
    `actor_on_sample`; per-agent, per-variable gradient clipping, `grad_clip`) and the same
    random numbers drawn from `generator` in the same order. Only for the profiles of the
    paper's actor-critic shapes (softmax head, one critic, no delay, no sharing)."""
    paper_shapes = (
        profile.action_head == "softmax"
        and not profile.twin_critics
        and profile.policy_delay == 1
        and not profile.share_parameters
    )
    if not paper_shapes:
        raise ValueError(f"the per-agent baseline does not implement profile {profile.name!r}")
    obs, action, reward, next_obs = (
        batch["obs"],
        batch["action"],
        batch["reward"],
        batch["next_obs"],
    )
    n, samples = len(agents), obs.shape[0]
    with torch.no_grad():
        next_logits = [a.target_actor(next_obs[:, j]) for j, a in enumerate(agents)]
        if profile.sample_target_actions:
            uniform = _uniform_draws(generator, n, samples)
            next_action = [_gumbel_softmax(lg, uniform[j]) for j, lg in enumerate(next_logits)]
        else:
            next_action = [torch.softmax(lg, -1) for lg in next_logits]
        next_joint = torch.stack(next_action, 1)  # (S, N, 5)
    actor_uniform = _uniform_draws(generator, n, samples) if profile.actor_on_sample else None
    for i, agent in enumerate(agents):
        with torch.no_grad():
            target = reward[:, i : i + 1] + profile.gamma * agent.target_critic(
                agent.critic_input(next_obs, next_joint)
            )
        q = agent.critic(agent.critic_input(obs, action))
        critic_loss = (q - target).pow(2).mean()
        agent.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        _clip_each(agent.critic, profile.grad_clip)
        agent.critic_optimizer.step()

        logits = agent.actor(obs[:, i])
        if actor_uniform is not None:
            own = _gumbel_softmax(logits, actor_uniform[i])
        else:
            own = torch.softmax(logits, -1)
        joint = action.clone()
        joint[:, i] = own
        q_pi = agent.critic(agent.critic_input(obs, joint))
        actor_loss = -q_pi.mean() + profile.actor_logit_reg * logits.pow(2).mean()
        agent.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=list(agent.actor.parameters()))
        _clip_each(agent.actor, profile.grad_clip)
        agent.actor_optimizer.step()
    with torch.no_grad():
        for agent in agents:
            for target_net, net in (
                (agent.target_actor, agent.actor),
                (agent.target_critic, agent.critic),
            ):
                for tp, p in zip(target_net.parameters(), net.parameters(), strict=True):
                    tp.lerp_(p, profile.tau)


def _clip_each(module: torch.nn.Module, max_norm: float | None) -> None:
    """Clip each parameter's gradient norm to `max_norm` separately (`nets.clip_grad_per_member`
    for one agent; the MADDPG reference's per-variable `clip_by_norm`)."""
    if max_norm is None:
        return
    for param in module.parameters():
        if param.grad is not None:
            torch.nn.utils.clip_grad_norm_([param], max_norm)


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
) -> tuple[float, float]:
    """(batched, naive) MADDPG update rounds per second, 3 agents, batch 1024.

    The two are timed in alternating chunks (`seconds` in all) and each figure is the median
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
        lambda: update_group(group, batch, generator),
        lambda: naive_update(naive, profile, batch, generator),
    )
    rates: list[list[float]] = [[] for _ in steps]
    for _ in range(chunks):
        for rate, step in zip(rates, steps, strict=True):
            rate.append(_rate(step, seconds / (chunks * len(steps))))
    batched, naive_rate = (float(np.median(r)) for r in rates)
    return batched, naive_rate


def train_rates(
    runs: dict[str, tuple[str, str, int]],
    rounds: int = 3,
    warmup_rounds: int = 4,
    num_envs: int = 64,
    task: str = "spread_mid",
) -> dict[str, float]:
    """Real env steps per second of training (collection + updates) for each named
    `(algo, profile, learner_threads)`, its rounds alternating with the others'.

    Each run plays `warmup_rounds` rounds of B episodes first (to fill its buffers past
    `learning_starts`), then `rounds` timed rounds; its figure is its steps over its time."""
    from mh_mujoco.learn.run import Run
    from mh_mujoco.task import load_task

    spec = load_task(task)
    live = {
        name: Run(spec, algo, PROFILES[profile], 0, num_envs, threads)
        for name, (algo, profile, threads) in runs.items()
    }
    try:
        for run in live.values():
            for _ in range(warmup_rounds):
                run.play_round()
        steps = dict.fromkeys(live, 0)
        seconds = dict.fromkeys(live, 0.0)
        for _ in range(rounds):
            for name, run in live.items():
                before, start = run.learning.env_steps, time.perf_counter()
                run.play_round()
                seconds[name] += time.perf_counter() - start
                steps[name] += run.learning.env_steps - before
    finally:
        for run in live.values():
            run.learner.close()
    return {name: steps[name] / seconds[name] for name in live}


def train_rate(
    rounds: int = 3,
    warmup_rounds: int = 4,
    num_envs: int = 64,
    task: str = "spread_mid",
    learner_threads: int = 2,
) -> float:
    """Real env steps per second of MH-DDPG training (collection + updates), `paper` profile."""
    runs = {"mhddpg": ("mhddpg", "paper", learner_threads)}
    return train_rates(runs, rounds, warmup_rounds, num_envs, task)["mhddpg"]


TRAIN_RUNS = {
    "train_env_steps_per_s_mhddpg_paper": ("mhddpg", "paper", 2),
    "train_env_steps_per_s_mhddpg_paper_1_thread": ("mhddpg", "paper", 1),
    "train_env_steps_per_s_maddpg_paper": ("maddpg", "paper", 2),
}
"""The training figures of `bench_learners` (algo, profile, learner_threads)."""


RECIPE = "high_nearest_path"
"""The recipe of `recipe_rates`."""


def recipe_rates(quick: bool = False) -> dict[str, float]:
    """`recipe_train_env_steps_per_s`, `seeds_3_over_1` and `seeds_3_over_1_bfloat16` (see the
    module docstring)."""
    from mh_mujoco.learn.overrides import apply_overrides, parse_overrides
    from mh_mujoco.learn.recipes import RECIPES
    from mh_mujoco.learn.run import Run, SeedRuns
    from mh_mujoco.task import load_task

    recipe = RECIPES[RECIPE]
    changes = {"update_every": recipe.update_every, **parse_overrides(list(recipe.sets))}
    num_envs, rounds, warmup = (16, 1, 3) if quick else (recipe.num_envs, 2, 2)
    if quick:
        changes["learning_starts"] = 256
    profile, task = apply_overrides(PROFILES[recipe.profile], load_task(recipe.task), changes)
    low, _ = apply_overrides(profile, task, {"hidden_precision": "bfloat16"})

    def seeds(chosen):
        return SeedRuns([Run(task, recipe.algo, chosen, s, num_envs, 1) for s in range(3)], 2)

    live = {"lone": Run(task, recipe.algo, profile, 0, num_envs, 2), "float32": seeds(profile)}
    live["bfloat16"] = seeds(low)
    seconds = dict.fromkeys(live, 0.0)
    try:
        for _ in range(warmup):
            for run in live.values():
                run.play_round()
        steps_before = live["lone"].learning.env_steps
        for _ in range(rounds):
            for name, run in live.items():
                start = time.perf_counter()
                run.play_round()
                seconds[name] += time.perf_counter() - start
        steps = live["lone"].learning.env_steps - steps_before
    finally:
        for run in live.values():
            run.learner.close()
    return {
        "recipe_train_env_steps_per_s": steps / seconds["lone"],
        "seeds_3_over_1": seconds["float32"] / seconds["lone"],
        "seeds_3_over_1_bfloat16": seconds["bfloat16"] / seconds["lone"],
        "recipe_rounds": rounds,
        "recipe_num_envs": num_envs,
    }


def bench_learners(quick: bool = False) -> dict:
    """The learner figures of `mh-mujoco bench` (see the module docstring)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        batched, naive = update_rates(seconds=0.5 if quick else 4.5)
        train = train_rates(TRAIN_RUNS, rounds=1 if quick else 3, warmup_rounds=4)
        recipe = recipe_rates(quick)
    finally:
        torch.set_num_threads(threads)
    return {
        "learner_updates_per_s": batched,
        "naive_learner_updates_per_s": naive,
        "learner_speedup": batched / naive,
        "train_env_steps_per_s": train["train_env_steps_per_s_mhddpg_paper"],
        **train,
        **recipe,
        "learner_batch": BATCH,
        "learner_agents": NUM_AGENTS,
        "torch_threads": 1,
        "learner_threads": 2,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(bench_learners(), indent=2))
