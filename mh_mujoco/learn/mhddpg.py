"""MH-DDPG (paper Algorithm 1): N x K actor-critics, one replay per level, learning at all levels.

Level k's group is a MADDPG group (centralised critics over the N agents of that level). The
environment (`HierarchyEnv`) runs the hierarchy: the top level acts on the task goals; each
step of a level k > 0 sets the subgoals of level k-1 to its next abstract positions, and level
k-1 then runs H_{k-1} steps (recursively, down to the H_0 real steps of level 0). This module
drives one episode of that loop from the learner's side: at every step it asks the env which
level acts (`env.acting_level`), lets that level's actors act, stores the transition in that
level's buffer and, every `update_every` transitions of that level, runs one update round of
all its agents. The hindsight transitions it stores besides (relabelled goals and subgoals,
the hindsight action; `Profile.hindsight_goals`, `.hindsight_subgoals`, `.upper_transitions`)
are made by `hindsight.py`.

DDPG and MADDPG are the K = 1 case of the same loop on the flat task (`TaskSpec.flat()`): one
group, one buffer, the real level runs the whole episode against the task goals.

With a helper thread (`make_learner(threads=2)`, the trainer's default) the update rounds of a
level k > 0 run there while this thread plays on with the levels below, which do not read that
level's networks or buffer: the rounds' minibatch indices and random numbers are drawn here, in
the order the rounds would draw them, and the level waits for its rounds before it acts again.
The trained result is bit-identical to one thread's.

`run_episodes` plays S seeds' runs in lockstep with one seed-stacked learner (`learn.seeds`,
`train --seeds`): each run keeps its own env, buffers and random streams, and every act and
update round is one batched call for all seeds (`maddpg.update_seeds`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from mh_mujoco.learn.buffer import ReplayBuffer
from mh_mujoco.learn.ddpg import make_ddpg
from mh_mujoco.learn.hindsight import add_hindsight_goals, add_hindsight_subgoals, hindsight_action
from mh_mujoco.learn.maddpg import (
    ActorCriticGroup,
    Profile,
    UpdateDraws,
    make_maddpg,
    update_draws,
    update_group,
    update_seeds,
)
from mh_mujoco.learn.nets import cartesian_dim, cartesian_features, load_adam_state
from mh_mujoco.learn.profiles import ProfileError

ALGORITHMS = ("ddpg", "maddpg", "mhddpg")


class HierarchicalLearner(nn.Module):
    """One actor-critic group per level (index k = level; DDPG and MADDPG have one).

    Args:
        algo: one of ALGORITHMS.
        groups: the level groups, level 0 first.
        rays: R_k per level (see `make_learner`).
        threads: 2: a helper thread runs the update rounds of the levels k > 0 while this
            thread goes on with the levels below (`run_episode`; the same result as 1).
    """

    def __init__(
        self,
        algo: str,
        groups: Sequence[ActorCriticGroup],
        rays: Sequence[int] = (),
        threads: int = 1,
    ) -> None:
        super().__init__()
        if threads not in (1, 2):
            raise ValueError(f"learner threads must be 1 or 2, got {threads!r}")
        self.algo = algo
        self.helper: ThreadPoolExecutor | None = None
        """The upper levels' update thread (threads 2), with this thread's torch threads."""
        self.jobs: dict[int, list[Future]] = {}
        """Per level, its update rounds queued on the helper (each returns its stats)."""
        if threads == 2:
            self.helper = ThreadPoolExecutor(
                max_workers=1,
                thread_name_prefix="learner-helper",
                initializer=torch.set_num_threads,
                initargs=(torch.get_num_threads(),),
            )
        self.rays = list(rays) or [0] * len(groups)
        """R_k, range readings that end level k's observation (`TaskSpec.sensing`)."""
        self.cartesian = bool(groups) and groups[0].profile.cartesian_inputs
        """Networks see `nets.cartesian_features` of the env observations (the profile's
        cartesian_inputs); the groups were built with those widths."""
        self.levels = nn.ModuleList(groups)  # registers the parameters
        self.groups: list[ActorCriticGroup] = list(groups)

    @property
    def num_levels(self) -> int:
        """K (1 for DDPG and MADDPG)."""
        return len(self.groups)

    @property
    def seeds(self) -> int:
        """S, the runs stacked in its groups (`learn.seeds`; 1 for a lone run)."""
        return self.groups[0].seeds if self.groups else 1

    def act(self, level: int, obs: np.ndarray, explore: bool, generator) -> np.ndarray:
        """Actions of level `level`'s agents. obs `(B, N, D_k)` -> float32 `(B, N, 5)` in [0, 1]
        (S seeds: `(S, B, N, D_k)` -> `(S, B, N, 5)`, `generator` one per seed)."""
        obs_t = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))
        return self.groups[level].act(self.inputs(obs_t, level), explore, generator).numpy()

    def inputs(self, obs: torch.Tensor, level: int = 0) -> torch.Tensor:
        """Network inputs of level k's env observations `(..., N, D_k)` (identity without
        cartesian_inputs)."""
        return cartesian_features(obs, self.rays[level]) if self.cartesian else obs

    def settle(self, level: int) -> dict[str, float]:
        """Wait for level `level`'s update rounds on the helper; their last round's stats
        (empty when none ran there)."""
        stats: dict[str, float] = {}
        for job in self.jobs.pop(level, []):
            stats = job.result()
        return stats

    def close(self) -> None:
        """Wait for the helper's rounds and stop it (the learner still acts and updates, on
        this thread alone)."""
        for level in list(self.jobs):
            self.settle(level)
        if self.helper is not None:
            self.helper.shutdown()
            self.helper = None

    def training_state(self) -> dict:
        """Weights (incl. targets) and optimiser states, tensors and primitives only."""
        return {
            "model": self.state_dict(),
            "optimizers": [
                {"actor": g.actor_optimizer.state_dict(), "critic": g.critic_optimizer.state_dict()}
                for g in self.groups
            ],
        }

    def load_training_state(self, state: dict) -> None:
        """Inverse of `training_state()`."""
        self.load_state_dict(state["model"])
        for group, optim_state in zip(self.groups, state["optimizers"], strict=True):
            load_adam_state(group.actor_optimizer, optim_state["actor"])
            load_adam_state(group.critic_optimizer, optim_state["critic"])


def make_learner(
    algo: str,
    *,
    num_agents: int,
    obs_dims: Sequence[int],
    profile: Profile,
    generator: torch.Generator | None,
    rays: Sequence[int] = (),
    threads: int = 1,
) -> HierarchicalLearner:
    """Build the learner of an algorithm.

    Args:
        algo: "ddpg" | "maddpg" (obs_dims of length 1, the flat task) | "mhddpg" (any K >= 1).
        num_agents: N.
        obs_dims: D_k per level, level 0 first (the env's; with `profile.cartesian_inputs` the
            networks get `nets.cartesian_dim(D_k)` inputs).
        profile: hyper-parameters.
        generator: torch generator for the initial weights.
        rays: per level, the values that end D_k after its pairs (the env's `tail_count(k)`:
            range readings, the heading with `heading_view`; () for none).
        threads: 1, or 2 for a helper thread for the upper levels' updates
            (`HierarchicalLearner`).

    The groups of the abstract levels k > 0 get `profile.upper_level()` (their noise scaled).
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGORITHMS)}")
    if algo != "mhddpg" and len(obs_dims) != 1:
        raise ValueError(f"{algo} runs on the flat task (one level), got {len(obs_dims)} levels")
    if algo == "ddpg" and profile.pooled_critic != "off":
        raise ProfileError(
            "pooled_critic pools the other robots in a centralised critic; DDPG's critics are "
            "local: use pooled_critic='off' with ddpg"
        )
    top = len(obs_dims) - 1
    groups = []
    for level, (d, r) in enumerate(zip(obs_dims, list(rays) or [0] * len(obs_dims), strict=True)):
        shape = dict(
            num_agents=num_agents,
            obs_dim=cartesian_dim(d, r) if profile.cartesian_inputs else d,
            profile=profile if level == 0 else profile.upper_level(),
            generator=generator,
        )
        if algo == "ddpg":
            groups.append(make_ddpg(**shape))
            continue
        pooled = profile.pooled_critic == "all" or (profile.pooled_critic == "top" and level == top)
        groups.append(make_maddpg(**shape, pooled_critic=pooled))
    return HierarchicalLearner(algo, groups, rays, threads)


@dataclass
class LearningState:
    """Replay buffers and update bookkeeping of every level (everything a resume needs besides
    the networks and random states).

    Args:
        buffers: one ReplayBuffer per level, level 0 first.
        update_every: transitions of a level between two of its update rounds.
        learning_starts: rows a level's buffer needs before it is updated.
    """

    buffers: list[ReplayBuffer]
    update_every: int
    learning_starts: int
    pending: list[int] = field(default_factory=list)
    """Transitions added to each level since its last update round."""
    updates: list[int] = field(default_factory=list)
    """Update rounds done per level."""
    env_steps: int = 0
    """Real (level-0) env steps taken, summed over the B envs."""
    last_stats: dict[str, float] = field(default_factory=dict)
    """The latest update's scalars, keys prefixed with the level (`level0/loss/critic`)."""

    def __post_init__(self) -> None:
        levels = len(self.buffers)
        self.pending = self.pending or [0] * levels
        self.updates = self.updates or [0] * levels

    def counters(self) -> dict:
        """Primitive counters for a checkpoint."""
        return {
            "pending": list(self.pending),
            "updates": list(self.updates),
            "env_steps": self.env_steps,
        }

    def load_counters(self, counters: dict) -> None:
        """Inverse of counters()."""
        self.pending = [int(x) for x in counters["pending"]]
        self.updates = [int(x) for x in counters["updates"]]
        self.env_steps = int(counters["env_steps"])


def make_learning_state(
    *,
    capacity: int,
    num_agents: int,
    obs_dims: Sequence[int],
    update_every: int,
    learning_starts: int,
) -> LearningState:
    """Empty buffers (one per level) and zeroed counters."""
    buffers = [ReplayBuffer(capacity, num_agents, d) for d in obs_dims]
    return LearningState(
        buffers=buffers, update_every=update_every, learning_starts=learning_starts
    )


def run_episode(
    env,
    learner: HierarchicalLearner,
    *,
    seed: int,
    explore: bool,
    generator: torch.Generator | None,
    learning: LearningState | None = None,
    sample_rng: np.random.Generator | None = None,
    fixed_levels: Mapping[int, Callable[[np.ndarray], np.ndarray]] | None = None,
) -> dict[str, np.ndarray]:
    """Run one synchronous episode in all B envs (Algorithm 1's `Train(K-1, S, G)`).

    Args:
        env: a HierarchyEnv with `env.num_levels == learner.num_levels`.
        learner: acts at every level.
        seed: passed to `env.reset(seed=...)`.
        explore: Gumbel noise on the actions (training) or deterministic (evaluation).
        generator: torch generator for the action and update noise.
        learning: buffers and counters; None: do not store or learn (evaluation).
        sample_rng: numpy generator for the minibatch indices (needed when learning).
        fixed_levels: levels that act by a given function of their observation `(B, N, D_k)
            -> (B, N, 5)` instead of the learner's actors; their transitions are neither
            stored nor learned from (`tools/parts.py` trains one level alone this way).

    Returns:
        The env's episode statistics: `(B,)` arrays `return`, `success`, `coverage`,
        `collisions`, `obstacle_hits`.
    """
    if learner.seeds != 1:
        raise ValueError("a seed-stacked learner plays with run_episodes")
    return run_episodes(
        [env],
        learner,
        seeds=[seed],
        explore=explore,
        generators=[generator],
        learnings=None if learning is None else [learning],
        sample_rngs=[sample_rng],
        fixed_levels=fixed_levels,
    )[0]


def run_episodes(
    envs: Sequence,
    learner: HierarchicalLearner,
    *,
    seeds: Sequence[int],
    explore: bool,
    generators: Sequence[torch.Generator | None],
    learnings: Sequence[LearningState] | None = None,
    sample_rngs: Sequence[np.random.Generator | None] = (),
    fixed_levels: Mapping[int, Callable[[np.ndarray], np.ndarray]] | None = None,
) -> list[dict[str, np.ndarray]]:
    """`run_episode` for S runs in lockstep, one env of B per run, with a learner of S seeds
    (`learner.seeds`; 1 for a lone run): seed s's env, reset seed, generator, buffers and
    minibatch generator are the s-th of each argument, and it plays and learns exactly as its
    lone run would, while every act and update round is one batched call for all S seeds.
    Returns each run's episode statistics."""
    for env, seed in zip(envs, seeds, strict=True):
        if env.num_levels != learner.num_levels:
            raise ValueError(f"env has {env.num_levels} levels, learner {learner.num_levels}")
        env.reset(seed=seed)
    if len(envs) != learner.seeds:
        raise ValueError(f"{len(envs)} envs for a learner of {learner.seeds} seeds")
    runs = range(len(envs))
    num_envs = envs[0].num_envs
    learning = learnings is not None
    lone = learner.seeds == 1
    fixed_levels = fixed_levels or {}
    top = envs[0].num_levels - 1
    hindsight = (
        learning
        and top not in fixed_levels
        and learner.groups[top].profile.hindsight_goals != "off"
    )
    top_steps: list[list] = [[] for _ in runs]  # each run's top-level transitions, for hindsight
    # Abstract levels that store where the level below got (Profile.upper_transitions): their
    # step waits here, per run (obs, action, start positions), until the level below has run
    # its segment, i.e. until a level >= k is about to act or the episode ends.
    achieving = {
        k
        for k in range(1, learner.num_levels)
        if learning
        and k not in fixed_levels
        and learner.groups[k].profile.upper_transitions != "plan"
    }
    waiting: dict[int, list[tuple]] = {}
    # Levels below the top that relabel their segments (Profile.hindsight_subgoals): each
    # collects its current segment's transitions with the subgoals they were made against.
    segments: dict[int, list[list]] = {
        k: [[] for _ in runs]
        for k in range(top)
        if learning
        and k not in fixed_levels
        and k not in achieving  # their rows are stored after the level below has run
        and learner.groups[k].profile.hindsight_subgoals != "off"
    }

    def record(level: int, run: int, obs, action, reward, next_obs) -> None:
        learnings[run].buffers[level].add(obs, action, reward, next_obs)
        if hindsight and level == top:
            top_steps[run].append((obs, action, reward, next_obs))
        if level in segments:
            segments[level][run].append(
                (obs, action, reward, next_obs, envs[run].targets(level).copy())
            )

    def learn(level: int) -> None:
        _maybe_update(learner, learnings, level, num_envs, generators, sample_rngs)

    def store_achieved(up_to: int) -> None:  # bottom-up: level k re-syncs to k-1 first
        for k in sorted(k for k in waiting if k <= up_to):
            kind = learner.groups[k].profile.upper_transitions
            extra = []
            for run, (obs, action, start) in zip(runs, waiting.pop(k), strict=True):
                env = envs[run]
                next_obs, reward, end = env.achieved_transition(k, start)
                achieving_action = (
                    hindsight_action(env, k, start, end) if kind != "achieved" else None
                )
                stored = action if kind != "hindsight" else achieving_action
                record(k, run, obs, stored, reward, next_obs)
                extra.append((obs, achieving_action, reward, next_obs))
            learn(k)
            if kind == "both":  # the extra rows do not count toward update_every
                for run, rows in zip(runs, extra, strict=True):
                    learnings[run].buffers[k].add(*rows)

    try:
        while True:
            level = envs[0].acting_level
            if waiting:
                store_achieved(level)
            starts = [
                env.level_state(level)[0].copy() if level in achieving else None for env in envs
            ]
            if level in fixed_levels:
                actions = [fixed_levels[level](env.observe(level)) for env in envs]
            else:
                if learning:  # its actor acts as updated by its due rounds
                    _settle(learner, learnings, level)
                if lone:
                    actions = [learner.act(level, envs[0].observe(level), explore, generators[0])]
                else:
                    obs = np.stack([env.observe(level) for env in envs])
                    actions = learner.act(level, obs, explore, generators)
            steps = [env.step(action) for env, action in zip(envs, actions, strict=True)]
            step = steps[0]
            if learning and step.level == 0:
                for run in runs:
                    learnings[run].env_steps += num_envs
            if learning and step.level not in fixed_levels:
                if step.level in achieving:
                    waiting[step.level] = [
                        (s.obs, s.action, start) for s, start in zip(steps, starts, strict=True)
                    ]
                else:
                    for run, s in zip(runs, steps, strict=True):
                        record(step.level, run, s.obs, s.action, s.reward, s.next_obs)
                    learn(step.level)
                if step.level in segments and step.segment_end:
                    for run in runs:
                        add_hindsight_subgoals(
                            envs[run],
                            learnings[run].buffers[step.level],
                            step.level,
                            segments[step.level][run],
                            learner.groups[step.level].profile.hindsight_subgoals,
                            sample_rngs[run],
                        )
                        segments[step.level][run] = []
            if step.episode_end:
                if waiting:
                    store_achieved(top)
                if hindsight:
                    for run in runs:
                        add_hindsight_goals(
                            envs[run],
                            learnings[run].buffers[top],
                            top_steps[run],
                            sample_rngs[run],
                            learner.groups[top].profile.hindsight_goals,
                        )
                return [s.episode for s in steps]
    finally:
        if learning:  # everything is updated when an episode's round returns
            for k in range(learner.num_levels):
                _settle(learner, learnings, k)


def _settle(learner: HierarchicalLearner, learnings: Sequence[LearningState], level: int) -> None:
    """Wait for level `level`'s rounds on the helper thread and record their stats (a
    stacked learner's: one dict per seed)."""
    stats = learner.settle(level)
    per_run = stats if isinstance(stats, list) else [stats]
    for learning, run_stats in zip(learnings, per_run, strict=False):  # {} when none ran
        learning.last_stats.update({f"level{level}/{k}": v for k, v in run_stats.items()})


def _maybe_update(
    learner: HierarchicalLearner,
    learnings: Sequence[LearningState],
    level: int,
    added: int,
    generators: Sequence[torch.Generator | None],
    sample_rngs: Sequence[np.random.Generator | None],
) -> None:
    """Count `added` transitions of `level` in each run; run the update rounds that are due
    (for S seeds one batched round per round that any seed has due: `maddpg.update_seeds`)."""
    if any(rng is None for rng in sample_rngs) or len(sample_rngs) != len(learnings):
        raise ValueError("learning needs a sample_rng for the minibatch indices")
    group = learner.groups[level]
    every = learnings[0].update_every
    if level > 0 and group.profile.update_every_upper is not None:
        every = group.profile.update_every_upper
    rounds = []
    for learning in learnings:
        learning.pending[level] += added
        if len(learning.buffers[level]) < max(learning.learning_starts, group.profile.batch_size):
            learning.pending[level] %= every
            rounds.append(0)
            continue
        rounds.append(learning.pending[level] // every)
        learning.pending[level] -= rounds[-1] * every
        learning.updates[level] += rounds[-1]
    if max(rounds) == 0:
        return
    _settle(learner, learnings, level)  # its group's state, read by update_draws, is final
    size = group.profile.batch_size
    # The rounds' random numbers, drawn now in the order the rounds would draw them one by one
    # (indices from sample_rng, noise from generator: two separate streams).
    plans = []
    for r in range(max(rounds)):
        active = [count > r for count in rounds]
        indices = [
            learning.buffers[level].sample_indices(size, rng) if takes_part else None
            for learning, rng, takes_part in zip(learnings, sample_rngs, active, strict=True)
        ]
        if learner.seeds == 1:
            plans.append((indices, update_draws(group, size, generators[0], ahead=r), active))
        else:
            draws = update_draws(group, size, generators, ahead=r, active=active)
            plans.append((indices, draws, active))
    buffers = [learning.buffers[level] for learning in learnings]
    if level > 0 and learner.helper is not None:
        # Nothing reads this level's group or buffer before the level acts again (or the round
        # of episodes ends), and each waits for these rounds then (`_settle`). This thread
        # gathers each round's minibatch and its input features, the helper updates: round r
        # runs there while this thread prepares round r + 1, then goes on with the levels below.
        jobs = learner.jobs.setdefault(level, [])
        for indices, draws, active in plans:
            batch = network_batch(learner, level, _gathered(buffers, indices))
            jobs.append(learner.helper.submit(_update, group, batch, draws, active))
    else:
        stats: dict | list = {}
        for indices, draws, active in plans:
            batch = network_batch(learner, level, _gathered(buffers, indices))
            stats = _update(group, batch, draws, active)
        per_run = stats if isinstance(stats, list) else [stats]
        for learning, run_stats in zip(learnings, per_run, strict=True):
            learning.last_stats.update({f"level{level}/{k}": v for k, v in run_stats.items()})


def _gathered(buffers: Sequence[ReplayBuffer], indices: Sequence) -> dict[str, torch.Tensor]:
    """A round's minibatch: a lone run's rows, or S seeds' stacked `(S, R, ...)`; a seed
    without a round this time gets another seed's rows (`update_seeds` leaves it as it was)."""
    if len(buffers) == 1:
        return buffers[0].rows(indices[0])
    donor = next(run for run, index in enumerate(indices) if index is not None)
    parts = [
        buffers[run if index is not None else donor].rows(
            index if index is not None else indices[donor]
        )
        for run, index in enumerate(indices)
    ]
    return {name: torch.stack([part[name] for part in parts]) for name in parts[0]}


def _update(group: ActorCriticGroup, batch, draws: UpdateDraws, active) -> dict | list:
    """One update round: `update_group` for a lone run's group, `update_seeds` for S seeds."""
    if group.seeds == 1:
        return update_group(group, batch, None, draws)
    return update_seeds(group, batch, draws, active)


def network_batch(
    learner: HierarchicalLearner, level: int, batch: dict[str, torch.Tensor]
) -> dict[str, torch.Tensor]:
    """A minibatch of level `level`'s env observations (as `ReplayBuffer.sample` returns it)
    with the learner's input features in place of the observations."""
    if learner.cartesian:
        batch["obs"] = learner.inputs(batch["obs"], level)
        batch["next_obs"] = learner.inputs(batch["next_obs"], level)
    return batch


def update_round(
    learner: HierarchicalLearner,
    level: int,
    batch: dict[str, torch.Tensor],
    generator: torch.Generator | None,
    draws: UpdateDraws | None = None,
) -> dict[str, float]:
    """One update round of level `level`'s group on a minibatch of env observations (as
    `ReplayBuffer.sample` returns it), with the learner's input features."""
    batch = network_batch(learner, level, batch)
    return update_group(learner.groups[level], batch, generator, draws)
