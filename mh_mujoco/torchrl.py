"""A batched TorchRL environment of a task's real level: B environments stepped in one call.

    env = mh_mujoco.torchrl_env("spread_low", num_envs=64, seed=0)
    td = env.rollout(40)  # (64, 40) TensorDict

The task is run flat (`TaskSpec.flat()`: the real robots against the task goals for T real steps,
as DDPG and MADDPG train), like the PettingZoo adapter, but all B environments step together
through `mujoco.batch` (no per-env Python loop). It follows the layout of TorchRL's VMAS env:

- `(group, "action")`: (B, N, 5) in [0, 1] (no-op, left, right, down, up; values outside are
  clipped, as in the batched env), or with `continuous_actions=False` a (B, N) index in 0..4
  that acts as the one-hot 5-vector (MPE's discrete actions).
- `(group, "observation")`: (B, N, D) float32, the real level's observation (docs/MODEL.md);
  with `cartesian_features=True`, (B, N, `nets.cartesian_dim(D, R)`): the same observation with
  `(d cos a, d sin a)` of each of its (distance, angle) pairs appended, R range readings aside
  (`mh_mujoco.learn.nets.cartesian_features`, what the learners' `cartesian_inputs` give their
  networks). `(group, "reward")`: (B, N, 1) float32. The group is "agents" unless `group=` says
  otherwise.
- `"state"`: (B, 4 N + 2 M) float32, every robot's [x, y, vx, vy], then every goal's [x, y].
- `"success"`, `"coverage"`, `"worst_goal_distance"`: (B, 1) float32 figures of the robots now,
  at reset and at every step; at the step where `"done"` is set they are the episode's.
- `"done"`, `"truncated"` (both set at step T), `"terminated"` (never: time limits are not
  terminal, docs/MODEL.md): (B, 1) bool.

Every environment keeps its own clock: its episode ends (done, truncated) at its own step T.
Started together, the B episodes end together, as the batched env's do. A reset with a
`"_reset"` mask (B, 1) restarts the masked environments alone (`HierarchyEnv.restart`: new
spawns and goals from the batch's Generator, the clock at 0) while the others go on, so
TorchRL's auto-reset and wrappers that end some episodes early work as with VMAS; stepping an
environment whose episode has ended, before resetting it, is refused. `set_seed(s)` re-seeds
the batch's one Generator at the next reset (full or partial): the B environments draw
distinct spawns and goals from it, and the same seed gives the same episodes. TensorDicts are
on the env's `device` (the CPU unless told). Needs the `torchrl` extra
(`pip install mh_mujoco[torchrl]`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from mh_mujoco.adapters import (
    GOAL_FIGURES,
    flat_task,
    global_state,
    goal_figures,
    resolve_seed,
    scene_renderer,
    state_size,
)
from mh_mujoco.env import HierarchyEnv, make_env
from mh_mujoco.learn.nets import cartesian_dim, cartesian_features
from mh_mujoco.task import TaskSpec

if TYPE_CHECKING:
    from mh_mujoco.sim.render import SceneRenderer

OPEN_ENDED = 2**62
"""The horizon of the HierarchyEnv under the adapter: it never ends an episode itself, the
adapter ends each environment's at its own step T."""


class RealLevelTorchEnv(EnvBase):
    """TorchRL EnvBase with batch_size [B] of a task's flat real level (see the module docstring).

    Args:
        task: a task name in `tasks/`, a path to a task file, or a TaskSpec.
        num_envs: B, environments stepped together.
        seed: seeds the batch's Generator (None: fresh entropy).
        continuous_actions: (B, N, 5) actions in [0, 1] (True) or (B, N) indices in 0..4.
        max_steps: episode length T in real steps (None: the task's).
        group: the agent group's name in the TensorDicts.
        device: where the TensorDicts live (the simulation is on the CPU).
        nthread: threads for MuJoCo's batch (0: all CPUs).
        cartesian_features: append the Cartesian offset of every (distance, angle) pair to
            the observation (`nets.cartesian_features`); False: the env's observation as is.
    """

    batch_locked = True

    def __init__(
        self,
        task: str | Path | TaskSpec,
        num_envs: int = 1,
        seed: int | None = None,
        *,
        continuous_actions: bool = True,
        max_steps: int | None = None,
        group: str = "agents",
        device: str | torch.device = "cpu",
        nthread: int = 0,
        cartesian_features: bool = False,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if not (isinstance(group, str) and group):
            raise ValueError(f"group must be a non-empty string, got {group!r}")
        if not isinstance(cartesian_features, bool):
            raise ValueError(
                f"cartesian_features must be True or False, got {cartesian_features!r}"
            )
        self.seed = resolve_seed(seed)
        """The seed the batch's Generator started from (drawn from entropy when None)."""
        spec = flat_task(task, max_steps)
        self.task: TaskSpec = spec
        """The flat task the adapter runs (its episode: `max_steps` real steps)."""
        self.env: HierarchyEnv = make_env(
            flat_task(spec, OPEN_ENDED), num_envs=num_envs, seed=self.seed, nthread=nthread
        )
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.num_envs, self.num_robots = num_envs, self.env.num_robots
        self.max_steps = spec.episode_steps
        self._elapsed = np.zeros(num_envs, dtype=np.int64)  # (B,) steps into each episode
        self.continuous_actions = continuous_actions
        self.cartesian_features = cartesian_features
        """The observation has the Cartesian offsets of its polar pairs appended."""
        self.rays = self.env.tail_count(0)
        """The values that end the env's observation after its polar pairs (range readings,
        the heading with `heading_view`)."""
        self.group = group
        self.agent_names = [f"robot_{i}" for i in range(self.num_robots)]
        self.group_map = {group: list(self.agent_names)}
        self._one_hot = np.eye(self.env.action_dim)
        self._pending_seed: int | None = None
        self._renderer: SceneRenderer | None = None
        self._make_specs()

    def _make_specs(self) -> None:
        n, dim = self.num_robots, self.env.obs_dim(0)
        if self.cartesian_features:
            dim = cartesian_dim(dim, self.rays)
        if self.continuous_actions:
            action = Bounded(0.0, 1.0, shape=(n, self.env.action_dim), dtype=torch.float32)
        else:
            action = Categorical(self.env.action_dim, shape=(n,), dtype=torch.int64)
        self.full_action_spec_unbatched = Composite(
            {self.group: Composite({"action": action}, shape=(n,))}
        )
        figures = {key: Unbounded(shape=(1,), dtype=torch.float32) for key in GOAL_FIGURES}
        self.full_observation_spec_unbatched = Composite(
            {
                self.group: Composite(
                    {"observation": Unbounded(shape=(n, dim), dtype=torch.float32)},
                    shape=(n,),
                ),
                "state": Unbounded(shape=(state_size(self.env),), dtype=torch.float32),
                **figures,
            }
        )
        self.full_reward_spec_unbatched = Composite(
            {
                self.group: Composite(
                    {"reward": Unbounded(shape=(n, 1), dtype=torch.float32)}, shape=(n,)
                )
            }
        )
        flag = Categorical(2, shape=(1,), dtype=torch.bool)
        self.full_done_spec_unbatched = Composite(
            {"done": flag, "terminated": flag.clone(), "truncated": flag.clone()}
        )

    # -- TorchRL's hooks -----------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        self._pending_seed = seed

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.num_envs).cpu().numpy()
        seed, self._pending_seed = self._pending_seed, None
        if mask is None or mask.all():
            obs = self.env.reset(seed=seed)
            self._elapsed[:] = 0
        elif mask.any():
            if seed is not None:
                self.env.rng = np.random.default_rng(seed)
            ids = np.flatnonzero(mask)
            obs = self.env.restart(ids)
            self._elapsed[ids] = 0
        else:
            self._pending_seed = seed  # nothing was reset: the seed waits for a reset
            obs = self.env.observe(0)
        return self._output(obs, None)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        ended = np.flatnonzero(self._elapsed >= self.max_steps)
        if len(ended):
            raise RuntimeError(
                f"environments {ended.tolist()} ended their episode at step {self.max_steps}: "
                "reset them (all, or a '_reset' mask) before stepping"
            )
        action = tensordict.get((self.group, "action")).detach().cpu().numpy()
        if not self.continuous_actions:
            if action.min() < 0 or action.max() >= self.env.action_dim:
                raise ValueError(f"discrete actions must be in 0..{self.env.action_dim - 1}")
            action = self._one_hot[action]
        step = self.env.step(action)
        self._elapsed += 1
        return self._output(step.next_obs, step.reward)

    def _output(self, obs: np.ndarray, reward: np.ndarray | None) -> TensorDict:
        """The TensorDict of one reset or step: (B, N, D) obs, (B, N) reward (None at reset);
        done where an environment's clock has reached T."""
        b, n = self.num_envs, self.num_robots
        observation = torch.from_numpy(np.ascontiguousarray(obs))
        if self.cartesian_features:
            observation = cartesian_features(observation, self.rays)
        agents = {"observation": observation}
        if reward is not None:
            agents["reward"] = torch.from_numpy(reward).reshape(b, n, 1)
        done = torch.from_numpy(self._elapsed >= self.max_steps).reshape(b, 1)
        source = {
            self.group: TensorDict(agents, batch_size=(b, n)),
            "state": torch.from_numpy(global_state(self.env)),
            "done": done,
            "terminated": torch.zeros((b, 1), dtype=torch.bool),
            "truncated": done.clone(),
        }
        for key, value in goal_figures(self.env).items():
            source[key] = torch.from_numpy(value.astype(np.float32)).reshape(b, 1)
        return TensorDict(source, batch_size=(b,), device=self.device)

    # -- extras ---------------------------------------------------------------------------------
    def render(
        self, mode: str = "rgb_array", env_index: int = 0, width: int = 480, height: int = 480
    ):
        """(height, width, 3) uint8 frame of environment `env_index` now (offscreen, EGL)."""
        if mode != "rgb_array":
            raise ValueError(f"unknown render mode {mode!r}; valid: 'rgb_array'")
        if not 0 <= env_index < self.num_envs:
            raise ValueError(f"env_index must be in [0, {self.num_envs - 1}], got {env_index}")
        renderer = self._renderer
        if renderer is None or (renderer.width, renderer.height) != (width, height):
            if renderer is not None:
                renderer.close()
            renderer = self._renderer = scene_renderer(self.env, width, height)
        real = self.env.real
        return renderer.render(real.qpos[env_index], real.mocap_pos[env_index])

    def close(self, *, raise_if_closed: bool = True) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close(raise_if_closed=raise_if_closed)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(task={self.task.name!r}, num_envs={self.num_envs}, "
            f"n_agents={self.num_robots}, max_steps={self.max_steps})"
        )


def torchrl_env(
    task: str | Path | TaskSpec, num_envs: int = 1, seed: int | None = None, **kwargs
) -> RealLevelTorchEnv:
    """The batched TorchRL env of `task`'s real level (see RealLevelTorchEnv)."""
    return RealLevelTorchEnv(task, num_envs=num_envs, seed=seed, **kwargs)
