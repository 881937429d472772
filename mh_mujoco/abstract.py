"""AbstractLevel: kinematic robots of an upper level (numpy only; never imports mujoco).

An abstract robot has no mass, no obstacles and no collisions. At full command it moves
(mu_k / mu_0) * v0 * dt per step, where v0 is the real robot's top speed and dt the real control
period; positions are clipped to the playable bounds shrunk by the robot radius.
"""

from __future__ import annotations

import numpy as np

from mh_mujoco.sim.robots import planar_command  # pure numpy, like this module


class AbstractLevel:
    """B environments x N kinematic robots.

    Attributes:
        positions: (B, N, 2) planar positions (m).
        velocities: (B, N, 2) the last step's displacement divided by `dt` (m/s).
        step_size: displacement (m) of a full-command step along one axis.
    """

    def __init__(
        self,
        *,
        num_envs: int,
        num_robots: int,
        bounds: np.ndarray,
        sensitivity_ratio: float,
        top_speed: float,
        dt: float,
        margin: float = 0.0,
    ):
        """Args:
        num_envs: B.
        num_robots: N.
        bounds: (2, 2) [[xmin, ymin], [xmax, ymax]] of the arena.
        sensitivity_ratio: mu_k / mu_0 (> 0).
        top_speed: v0, the real robot's top speed (m/s).
        dt: the real level's control period (s).
        margin: the bounds are shrunk by this much (the robot radius).
        """
        if sensitivity_ratio <= 0 or top_speed <= 0 or dt <= 0:
            raise ValueError("sensitivity_ratio, top_speed and dt must all be > 0")
        bounds = np.asarray(bounds, dtype=np.float64)
        self.low = bounds[0] + margin
        self.high = bounds[1] - margin
        self.dt = dt
        self.step_size = sensitivity_ratio * top_speed * dt
        self.positions = np.zeros((num_envs, num_robots, 2))
        self.velocities = np.zeros((num_envs, num_robots, 2))

    def reset(self, env_ids: np.ndarray, positions: np.ndarray) -> None:
        """Place the robots of envs `env_ids` (b,) at `positions` (b, N, 2), at rest."""
        self.positions[env_ids] = np.clip(positions, self.low, self.high)
        self.velocities[env_ids] = 0.0

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Move every robot by step_size * u; returns the new (B, N, 2) positions."""
        previous = self.positions
        self.positions = np.clip(
            previous + self.step_size * planar_command(actions), self.low, self.high
        )
        self.velocities = (self.positions - previous) / self.dt
        return self.positions
