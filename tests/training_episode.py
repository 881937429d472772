"""A test helper: one training episode of a learner on a fresh env, for tests that check
what a training option stores in the buffers (not a test module: no test_ prefix)."""

import dataclasses

import numpy as np
import torch

import mh_mujoco
from mh_mujoco.learn.mhddpg import make_learner, make_learning_state, run_episode
from mh_mujoco.learn.profiles import PROFILES


def small_profile(**fields):
    """The strong profile at a size one episode can train (16 units, batches of 32, learning
    from 64 rows), with `fields` changed."""
    return dataclasses.replace(
        PROFILES["strong"], hidden_units=16, batch_size=32, learning_starts=64, **fields
    )


def one_training_episode(task, algo, profile, *, num_envs=4):
    """Play one exploring, learning episode of `algo` with `profile` on `task` (a name or
    TaskSpec); returns the env (after the episode) and the LearningState (buffers, counts)."""
    env = mh_mujoco.make_env(task, num_envs=num_envs, seed=0, flat=algo != "mhddpg")
    dims = [env.obs_dim(k) for k in range(env.num_levels)]
    learner = make_learner(
        algo, num_agents=env.num_robots, obs_dims=dims, profile=profile,
        generator=torch.Generator().manual_seed(0),
    )  # fmt: skip
    learning = make_learning_state(
        capacity=10_000, num_agents=env.num_robots, obs_dims=dims, update_every=64,
        learning_starts=64,
    )  # fmt: skip
    try:
        run_episode(
            env, learner, seed=5, explore=True, generator=torch.Generator().manual_seed(1),
            learning=learning, sample_rng=np.random.default_rng(2),
        )  # fmt: skip
    finally:
        learner.close()
    return env, learning
