"""mh_mujoco: a MuJoCo benchmark for cooperative multi-robot hierarchical RL (MH-DDPG)."""

import os as _os

# Offscreen rendering without a display: EGL must be chosen before mujoco is first imported.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"


def make_env(task, num_envs: int = 1, seed: int = 0, **kwargs):
    """The batched HierarchyEnv of a task; see `mh_mujoco.env.make_env`."""
    from mh_mujoco.env import make_env as _make_env

    return _make_env(task, num_envs=num_envs, seed=seed, **kwargs)


def parallel_env(task, render_mode=None, max_cycles=None, seed=None, **kwargs):
    """A PettingZoo ParallelEnv of the task's real level, by PettingZoo's conventions; see
    `mh_mujoco.pettingzoo`."""
    from mh_mujoco.pettingzoo import parallel_env as _parallel_env

    return _parallel_env(task, render_mode=render_mode, max_cycles=max_cycles, seed=seed, **kwargs)


def torchrl_env(task, num_envs: int = 1, seed=None, **kwargs):
    """A batched TorchRL EnvBase (batch_size [num_envs]) of the task's real level; see
    `mh_mujoco.torchrl`. Needs the `torchrl` extra."""
    try:
        from mh_mujoco.torchrl import torchrl_env as _torchrl_env
    except ImportError as exc:
        raise ImportError(
            f"mh_mujoco.torchrl_env needs the torchrl extra: pip install 'mh_mujoco[torchrl]' ({exc})"
        ) from exc

    return _torchrl_env(task, num_envs=num_envs, seed=seed, **kwargs)
