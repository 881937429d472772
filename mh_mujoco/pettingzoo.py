"""PettingZoo ParallelEnv of a task's real level alone (one environment, flat: T real steps
against the task goals), with Gymnasium spaces. For throughput use the batched `make_env`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mh_mujoco.env import HierarchyEnv, make_env
from mh_mujoco.task import TaskSpec


class RealLevelParallelEnv(ParallelEnv):
    """Agents `robot_0` .. `robot_{N-1}`; each acts with 5 values in [0, 1] (docs/MODEL.md)."""

    metadata = {"name": "mh_mujoco_real_level_v0", "render_modes": []}

    def __init__(self, task: str | Path | TaskSpec, seed: int = 0):
        self.env: HierarchyEnv = make_env(task, num_envs=1, seed=seed, flat=True, nthread=1)
        self.possible_agents = [f"robot_{i}" for i in range(self.env.num_robots)]
        self.agents: list[str] = []
        self.render_mode = None
        obs_dim, action_dim = self.env.obs_dim(0), self.env.action_dim
        self.observation_spaces = {
            agent: spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float32)
            for agent in self.possible_agents
        }
        self.action_spaces = {
            agent: spaces.Box(0.0, 1.0, shape=(action_dim,), dtype=np.float32)
            for agent in self.possible_agents
        }

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def _split(self, batch: np.ndarray) -> dict[str, np.ndarray]:
        return {agent: batch[0, i] for i, agent in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return self._split(obs), {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(
                f"actions missing for agents {missing}; expected one (5,) action each of {self.agents}"
            )
        batch = np.stack(
            [np.asarray(actions[agent], dtype=np.float64) for agent in self.possible_agents]
        )[None]
        step = self.env.step(batch)
        obs = self._split(step.next_obs)
        rewards = {agent: float(step.reward[0, i]) for i, agent in enumerate(self.possible_agents)}
        done = step.episode_end
        terminations = {agent: False for agent in self.agents}
        truncations = {agent: done for agent in self.agents}
        infos: dict[str, dict] = {agent: {} for agent in self.agents}
        if done:
            summary = {key: float(value[0]) for key, value in step.episode.items()}
            infos = {agent: {"episode": summary} for agent in self.agents}
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def close(self) -> None:
        self.agents = []


def parallel_env(task: str | Path | TaskSpec, seed: int = 0) -> RealLevelParallelEnv:
    """The PettingZoo ParallelEnv of `task`'s real level."""
    return RealLevelParallelEnv(task, seed=seed)
