"""PettingZoo environments of a task's real level, one environment, run flat (T real steps
against the task goals, as DDPG and MADDPG train), by PettingZoo's conventions.

    env = mh_mujoco.parallel_env("spread_low", render_mode="rgb_array", max_cycles=None, seed=None)
    observations, infos = env.reset(seed=0)

- Agents `robot_0` .. `robot_{N-1}`; each acts with 5 values in [0, 1] (no-op, left, right, down,
  up; docs/MODEL.md). Values outside [0, 1] are clipped, as in the batched env; a wrong shape or
  a NaN is refused with a ValueError.
- Observation spaces are Boxes with the bounds the observation has (positions, distances,
  angles; velocities are unbounded). `state()` / `state_space`: every robot's [x, y, vx, vy],
  then every goal's [x, y].
- Infos hold `success`, `coverage` and `worst_goal_distance` (of the robots now) at reset and at
  every step; at the episode's last step they are the episode's figures. The whole summary of
  the last finished episode (return, collisions, ...) is `last_episode`.
- The episode is `max_cycles` real steps (default: the task's T) and ends by truncation of
  every agent; a step after that raises a RuntimeError that says to call reset().
- `render()` returns an (H, W, 3) uint8 frame with render_mode="rgb_array" (offscreen, EGL).

`env(...)` is the AEC version (PettingZoo's parallel_to_aec). For throughput use the batched
`mh_mujoco.make_env` or `mh_mujoco.torchrl_env`: this adapter steps one environment.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec

from mh_mujoco.adapters import (
    flat_task,
    global_state,
    goal_figures,
    observation_bounds,
    resolve_seed,
    scene_renderer,
    state_bounds,
)
from mh_mujoco.env import HierarchyEnv, make_env
from mh_mujoco.task import TaskSpec

if TYPE_CHECKING:
    from mh_mujoco.sim.render import SceneRenderer

RENDER_MODES = ("rgb_array",)


class RealLevelParallelEnv(ParallelEnv):
    """The PettingZoo ParallelEnv of one environment of a task's flat real level.

    Args:
        task: a task name in `tasks/`, a path to a task file, or a TaskSpec.
        render_mode: None or "rgb_array".
        max_cycles: episode length in real steps (None: the task's T; success is judged at the
            episode's last step).
        seed: seeds the env's Generator (None: fresh entropy); `reset(seed=...)` re-seeds it.
        width, height: rendered frame size in pixels.
    """

    metadata = {
        "name": "mh_mujoco_real_level_v1",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self,
        task: str | Path | TaskSpec,
        render_mode: str | None = None,
        max_cycles: int | None = None,
        seed: int | None = None,
        *,
        width: int = 480,
        height: int = 480,
    ):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: None, 'rgb_array'")
        spec = flat_task(task, max_cycles)
        self.seed = resolve_seed(seed)
        """The seed the env's Generator started from (drawn from entropy when None)."""
        self.env: HierarchyEnv = make_env(spec, num_envs=1, seed=self.seed, nthread=1)
        self.render_mode = render_mode
        self.max_cycles = self.env.episode_steps
        self.metadata = dict(self.metadata, render_fps=round(1.0 / spec.control_dt))
        self.possible_agents = [f"robot_{i}" for i in range(self.env.num_robots)]
        self.agents: list[str] = []
        self.last_episode: dict[str, float] | None = None
        self._size = (width, height)
        self._renderer: SceneRenderer | None = None
        self._started = False
        low, high = observation_bounds(self.env)
        self.observation_spaces = {
            agent: spaces.Box(low, high, dtype=np.float32) for agent in self.possible_agents
        }
        self.action_spaces = {
            agent: spaces.Box(0.0, 1.0, shape=(self.env.action_dim,), dtype=np.float32)
            for agent in self.possible_agents
        }
        self.state_space = spaces.Box(*state_bounds(self.env), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def state(self) -> np.ndarray:
        """(4 N + 2 M,) float32 global state (see the module docstring)."""
        if not self._started:
            raise RuntimeError("call reset() before state()")
        return global_state(self.env)[0]

    def _split(self, batch: np.ndarray) -> dict[str, np.ndarray]:
        return {agent: batch[0, i] for i, agent in enumerate(self.possible_agents)}

    def _infos(self) -> dict[str, dict[str, float]]:
        figures = {key: float(value[0]) for key, value in goal_figures(self.env).items()}
        return {agent: dict(figures) for agent in self.possible_agents}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._started = True
        return self._split(obs), self._infos()

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError(
                "the episode has ended (every agent was truncated after "
                f"{self.max_cycles} steps) or not begun; call reset() before step()"
            )
        missing = [agent for agent in self.agents if agent not in actions]
        unknown = [agent for agent in actions if agent not in self.possible_agents]
        if missing or unknown:
            raise ValueError(
                f"actions must have one (5,) action for each of {self.agents}; "
                f"missing {missing}, unknown {unknown}"
            )
        batch = np.stack([np.asarray(actions[agent]) for agent in self.possible_agents])[None]
        step = self.env.step(batch)
        obs = self._split(step.next_obs)
        rewards = {agent: float(step.reward[0, i]) for i, agent in enumerate(self.possible_agents)}
        done = step.episode_end
        terminations = {agent: False for agent in self.agents}
        truncations = {agent: done for agent in self.agents}
        infos = self._infos()
        if step.episode is not None:
            self.last_episode = {key: float(value[0]) for key, value in step.episode.items()}
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """(height, width, 3) uint8 frame of the scene now (render_mode "rgb_array")."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() without a render_mode does nothing; pass render_mode='rgb_array'"
            )
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            self._renderer = scene_renderer(self.env, *self._size)
        return self._renderer.render(self.env.real.qpos[0], self.env.real.mocap_pos[0])

    def close(self) -> None:
        self.agents = []
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(
    task: str | Path | TaskSpec,
    render_mode: str | None = None,
    max_cycles: int | None = None,
    seed: int | None = None,
    **kwargs,
) -> RealLevelParallelEnv:
    """The PettingZoo ParallelEnv of `task`'s real level (see RealLevelParallelEnv)."""
    return RealLevelParallelEnv(
        task, render_mode=render_mode, max_cycles=max_cycles, seed=seed, **kwargs
    )


def env(task: str | Path | TaskSpec, **kwargs):
    """The AEC version of `parallel_env(task, **kwargs)` (PettingZoo's parallel_to_aec)."""
    return parallel_to_aec(parallel_env(task, **kwargs))
