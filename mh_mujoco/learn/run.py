"""A training run's live state: the env (one per training arena), the learner, the replay
buffers and the random streams, and one round of B episodes (`Run.play_round`); its checkpoint
(`Run.state`, `Run.load`). The run dir around it is `trainer`'s."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from mh_mujoco.errors import UserError
from mh_mujoco.learn.mhddpg import (
    HierarchicalLearner,
    LearningState,
    make_learner,
    make_learning_state,
    run_episode,
    run_episodes,
)
from mh_mujoco.learn.profiles import Profile
from mh_mujoco.learn.rundir import CHECKPOINT_FORMAT, one_line
from mh_mujoco.task import TaskSpec


def episode_seed(seed: int, round_index: int) -> int:
    """The env reset seed of round `round_index` of a run (or an evaluation) seeded `seed`."""
    return int(np.random.SeedSequence([seed, round_index]).generate_state(1)[0])


PATH_CACHE_BUDGET_MB = 1024.0
"""The path fields that a run's training arenas cache, all together (each arena gets an equal
share; `sim.geodesic`). A run on one arena keeps the env's own, uncapped cache."""
ARENA_STREAM = 0x41524E41
"""Mixed into the seed of the arena draws, so they are a stream of their own."""


def training_arena(seed: int, round_index: int, count: int, curriculum_rounds: int = 0) -> int:
    """The index of the training arena that round `round_index` of a run of `seed` plays: a
    function of the two alone, so that a resume draws exactly as a straight run. With
    `curriculum_rounds` C (`TaskSpec.arena_curriculum_rounds`) the round draws among the first
    min(count, 1 + floor(round count / C)) arenas only."""
    opened = count
    if curriculum_rounds:
        opened = min(count, 1 + round_index * count // curriculum_rounds)
    return int(np.random.default_rng([seed, round_index, ARENA_STREAM]).integers(opened))


def arena_env(task, arena, obs_dims, num_envs, seed, algo, physics_threads, cache_mb):
    """The training env of one of the task's arenas; UserError when the arena breaks a rule or
    its observations would not fit the run's networks."""
    import mh_mujoco

    env = mh_mujoco.make_env(
        dataclasses.replace(task, arena=arena, training_arenas=(), arena_curriculum_rounds=0),
        num_envs=num_envs,
        seed=seed,
        flat=algo != "mhddpg",
        nthread=physics_threads,
        path_cache_mb=cache_mb,
    )
    dims = [env.obs_dim(k) for k in range(env.num_levels)]
    if dims != obs_dims:
        raise UserError(
            f"training arena {arena!r} gives observations of {dims} values per level, the run's "
            f"networks take {obs_dims}"
        )
    return env


class Run:
    """Everything live in a training run: env, learner, buffers, random states
    (`learner_threads`: see `TrainConfig`)."""

    def __init__(
        self,
        task: TaskSpec,
        algo: str,
        profile: Profile,
        seed: int,
        num_envs: int,
        learner_threads: int = 1,
        physics_threads: int = 0,
    ) -> None:
        import mh_mujoco

        self.task, self.algo, self.profile, self.seed = task, algo, profile, seed
        self.env = mh_mujoco.make_env(
            task, num_envs=num_envs, seed=seed, flat=algo != "mhddpg", nthread=physics_threads
        )
        obs_dims = [self.env.obs_dim(k) for k in range(self.env.num_levels)]
        self.training_envs = [self.env]
        if task.training_arenas:  # one env per arena, built (and checked) before training
            cache_mb = PATH_CACHE_BUDGET_MB / len(task.training_arenas)
            self.training_envs = [
                arena_env(task, arena, obs_dims, num_envs, seed, algo, physics_threads, cache_mb)
                for arena in task.training_arenas
            ]
        init_seed, noise_seed, sample_seed = np.random.SeedSequence(seed).generate_state(
            3, np.uint64
        )
        self.learner: HierarchicalLearner = make_learner(
            algo,
            num_agents=self.env.num_robots,
            obs_dims=obs_dims,
            profile=profile,
            generator=torch.Generator().manual_seed(int(init_seed)),
            rays=[self.env.tail_count(k) for k in range(self.env.num_levels)],
            threads=learner_threads,
        )
        self.noise = torch.Generator().manual_seed(int(noise_seed))
        self.sample_rng = np.random.default_rng(int(sample_seed))
        self.learning: LearningState = make_learning_state(
            capacity=profile.buffer_capacity,
            num_agents=self.env.num_robots,
            obs_dims=obs_dims,
            update_every=profile.update_every,
            learning_starts=profile.learning_starts,
        )
        self.rounds = 0
        self.episodes = 0
        self.wall_s = 0.0
        self.pending_rows: list[str] = []
        """metrics.csv lines of episodes played but past the run's total (the last round's
        overshoot): a resume records them before it plays on, as a straight run would have."""

    def play_round(self) -> dict[str, np.ndarray]:
        """One training round of B episodes (in the round's arena: `training_arena`)."""
        self.choose_arena()
        stats = run_episode(
            self.env,
            self.learner,
            seed=episode_seed(self.seed, self.rounds),
            explore=True,
            generator=self.noise,
            learning=self.learning,
            sample_rng=self.sample_rng,
        )
        self.rounds += 1
        return stats

    def choose_arena(self) -> None:
        """Make `env` the arena of the round it plays next (`training_arena`)."""
        if self.task.training_arenas:
            self.env = self.training_envs[
                training_arena(
                    self.seed,
                    self.rounds,
                    len(self.training_envs),
                    self.task.arena_curriculum_rounds,
                )
            ]

    def state(self) -> dict:
        """A checkpoint: tensors and primitive containers only."""
        return {
            "format": CHECKPOINT_FORMAT,
            "algo": self.algo,
            "rounds": self.rounds,
            "episodes": self.episodes,
            "wall_s": self.wall_s,
            "pending_metrics": list(self.pending_rows),
            "learner": self.learner.training_state(),
            "buffers": [b.state_dict() for b in self.learning.buffers],
            "counters": self.learning.counters(),
            "rng": {"noise": self.noise.get_state(), "sample": self.sample_rng.bit_generator.state},
        }

    def load(self, state: dict) -> None:
        """Inverse of state(); UserError when the checkpoint does not fit this run."""
        try:
            self._load(state)
        except InexactResume as exc:
            raise UserError(f"cannot resume: {exc}; train a new run instead") from None
        except (KeyError, TypeError, ValueError, RuntimeError, IndexError) as exc:
            raise UserError(
                f"the checkpoint does not match the run's config.json ({one_line(exc)}); "
                "it was not written by this run"
            ) from exc

    def _load(self, state: dict) -> None:
        if state.get("algo") != self.algo:
            raise ValueError(f"it holds a {state.get('algo')!r} learner, not {self.algo!r}")
        self.learner.load_training_state(state["learner"])
        for buffer, buffer_state in zip(self.learning.buffers, state["buffers"], strict=True):
            buffer.load_state_dict(buffer_state)
        self.learning.load_counters(state["counters"])
        self.noise.set_state(state["rng"]["noise"])
        self.sample_rng.bit_generator.state = state["rng"]["sample"]
        self.rounds, self.episodes = int(state["rounds"]), int(state["episodes"])
        self.wall_s = float(state["wall_s"])
        self.pending_rows = [str(line) for line in state.get("pending_metrics", [])]
        if "pending_metrics" not in state and self.episodes % self.env.num_envs:
            raise InexactResume(
                f"its checkpoint at {self.episodes} episodes ends inside a round of "
                f"B = {self.env.num_envs} and predates the record of that round's other "
                "episodes, so a resume would differ from a straight run"
            )


class SeedRuns:
    """S runs of one configuration that differ only in their seed, played and learned in
    lockstep with one seed-stacked learner (`learn.seeds`): each run keeps its own envs,
    buffers, random streams and counters, and plays the rounds its lone run would. `runs[s]`
    is seed s's `Run`; its `learner` is brought up to date by `sync_learners` (for its
    checkpoint)."""

    def __init__(self, runs: list[Run], learner_threads: int = 1) -> None:
        from mh_mujoco.learn.seeds import stack_learners

        self.runs = runs
        self.learner = stack_learners([run.learner for run in runs], learner_threads)

    def play_round(self) -> list[dict[str, np.ndarray]]:
        """One training round of B episodes in every run (each in its round's arena)."""
        for run in self.runs:
            run.choose_arena()
        stats = run_episodes(
            [run.env for run in self.runs],
            self.learner,
            seeds=[episode_seed(run.seed, run.rounds) for run in self.runs],
            explore=True,
            generators=[run.noise for run in self.runs],
            learnings=[run.learning for run in self.runs],
            sample_rngs=[run.sample_rng for run in self.runs],
        )
        for run in self.runs:
            run.rounds += 1
        return stats

    def sync_learners(self) -> None:
        """Give each run its seed's lone learner (copies of the stacked one's state)."""
        from mh_mujoco.learn.seeds import seed_learner

        for seed, run in enumerate(self.runs):
            run.learner = seed_learner(self.learner, seed)


class InexactResume(Exception):
    """A checkpoint from which no resume can equal a straight run."""
