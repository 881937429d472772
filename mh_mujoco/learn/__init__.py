"""Learners: DDPG, MADDPG and MH-DDPG on batched (agents-as-a-dimension) PyTorch networks.

Public API:
- `train(TrainConfig(...)) -> run_dir` (with `seeds`: a list of run dirs, one per seed, trained
  batched), `evaluate(run_dir, episodes, seed) -> dict` (commands)
- `plot_runs(run_dirs, out_png)` (plot), `bench_learners(quick) -> dict` (bench)
- `PROFILES`, `Profile` (profiles): the hyper-parameter profiles `paper` (the paper's Table I),
  `strong` (the learners that solve the 3-robot tasks) and `maddpg-reference`
- `ALGORITHMS`, `make_learner`, `run_episode`, `run_episodes` (mhddpg); `ActorCriticGroup`,
  `update_group`, `update_seeds` (maddpg); `stack_learners`, `seed_learner` (seeds: S seeds
  as one learner); `ReplayBuffer` (buffer); `BatchedMLP` (nets)

Imports are lazy so that `import mh_mujoco.learn` does not pull in torch or matplotlib.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "train": "trainer",
    "evaluate": "commands",
    "TrainConfig": "trainer",
    "plot_runs": "plot",
    "bench_learners": "bench",
    "PROFILES": "profiles",
    "Profile": "profiles",
    "ActorCriticGroup": "maddpg",
    "update_group": "maddpg",
    "update_seeds": "maddpg",
    "stack_learners": "seeds",
    "seed_learner": "seeds",
    "run_episodes": "mhddpg",
    "ALGORITHMS": "mhddpg",
    "make_learner": "mhddpg",
    "run_episode": "mhddpg",
    "ReplayBuffer": "buffer",
    "BatchedMLP": "nets",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'mh_mujoco.learn' has no attribute {name!r}")
    return getattr(importlib.import_module(f"mh_mujoco.learn.{_EXPORTS[name]}"), name)
