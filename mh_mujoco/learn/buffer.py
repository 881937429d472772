"""Replay buffer of one level: preallocated float32 numpy arrays, a ring of `capacity` rows.

A row is one joint transition of the N robots of one environment at one step of the level:
`obs (N, D)`, `action (N, 5)`, `reward (N,)`, `next_obs (N, D)`. No `done` is stored: episodes
end only by the time limit, and like the MADDPG reference code we bootstrap through it
(done = False for every transition, i.e. truncation, not termination).

Memory: `capacity * N * (2 * D + A + 1) * 4` bytes. For the paper's 1e6 rows, 3 robots, 3 goals
(level-0 observation D = 14: position 2, velocity 2, 3 goals x 2 polar, 2 robots x 2 polar)
that is 1e6 * 3 * 34 * 4 B = 408 MB. Arrays come from `np.zeros`, which the OS backs lazily, so
only rows actually written take memory.
"""

from __future__ import annotations

import numpy as np
import torch

FIELDS = ("obs", "action", "reward", "next_obs")


def buffer_bytes(capacity: int, num_agents: int, obs_dim: int, action_dim: int = 5) -> int:
    """Bytes a full buffer occupies."""
    return capacity * num_agents * (2 * obs_dim + action_dim + 1) * 4


class ReplayBuffer:
    """Ring buffer of joint transitions of one level.

    Args:
        capacity: rows kept; the oldest are overwritten.
        num_agents: N.
        obs_dim: D, the level's observation size.
        action_dim: 5.
    """

    def __init__(self, capacity: int, num_agents: int, obs_dim: int, action_dim: int = 5) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.obs = np.zeros((self.capacity, num_agents, obs_dim), np.float32)
        self.action = np.zeros((self.capacity, num_agents, action_dim), np.float32)
        self.reward = np.zeros((self.capacity, num_agents), np.float32)
        self.next_obs = np.zeros((self.capacity, num_agents, obs_dim), np.float32)
        self.size = 0
        """Rows filled."""
        self.cursor = 0
        """Next row to write."""
        self.added = 0
        """Rows ever added (counter, not capped by capacity)."""

    def __len__(self) -> int:
        return self.size

    def add(
        self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray
    ) -> None:
        """Append B transitions.

        Args:
            obs: `(B, N, D)`.
            action: `(B, N, 5)`.
            reward: `(B, N)`.
            next_obs: `(B, N, D)`.
        """
        count = obs.shape[0]
        if count > self.capacity:  # keep only the newest rows
            obs, action, reward, next_obs = (
                x[-self.capacity :] for x in (obs, action, reward, next_obs)
            )
            self.added += count - self.capacity
            count = self.capacity
        rows = (self.cursor + np.arange(count)) % self.capacity
        self.obs[rows] = obs
        self.action[rows] = action
        self.reward[rows] = reward
        self.next_obs[rows] = next_obs
        self.cursor = (self.cursor + count) % self.capacity
        self.size = min(self.size + count, self.capacity)
        self.added += count

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """Uniform minibatch with replacement.

        Returns:
            dict with `obs (S, N, D)`, `action (S, N, 5)`, `reward (S, N)`, `next_obs (S, N, D)`
            float32 tensors (S = batch_size).
        """
        return self.rows(self.sample_indices(batch_size, rng))

    def sample_indices(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        """The row indices `sample` draws, `(S,)`: uniform with replacement over the filled rows."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        return rng.integers(0, self.size, size=batch_size)

    def rows(self, index: np.ndarray) -> dict[str, torch.Tensor]:
        """The rows `index` `(S,)` as `sample` returns them."""
        return {name: torch.from_numpy(getattr(self, name)[index]) for name in FIELDS}

    def state_dict(self) -> dict:
        """Tensors of the filled rows (in storage order) and the counters; torch.load-safe."""
        state: dict = {
            name: torch.from_numpy(getattr(self, name)[: self.size].copy()) for name in FIELDS
        }
        state.update(size=self.size, cursor=self.cursor, added=self.added, capacity=self.capacity)
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restore from `state_dict()`; the capacity and shapes must match."""
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"buffer capacity {state['capacity']} != {self.capacity}")
        size = int(state["size"])
        for name in FIELDS:
            data = state[name].numpy()
            target = getattr(self, name)
            if data.shape[1:] != target.shape[1:] or data.shape[0] != size:
                raise ValueError(
                    f"buffer field {name} has shape {tuple(data.shape)}, expected ({size}, {target.shape[1:]})"
                )
            target[:size] = data
        self.size = size
        self.cursor = int(state["cursor"])
        self.added = int(state["added"])
