"""AbstractLevel: kinematic robots of an upper level (numpy only; never imports mujoco).

An abstract robot has no mass and no collisions. At full command it moves
(mu_k / mu_0) * v0 * dt per step, where v0 is the real robot's top speed and dt the real control
period; positions are clipped to the playable bounds shrunk by the robot radius. In the paper's
model ("free" moves) it passes through obstacles. With a free-space grid ("slide" moves, the
TaskSpec option `abstract_moves`) a move is taken in short sub-moves, each of which must end on
a free cell: a blocked sub-move keeps the part along x or along y that is free (it slides
along the obstacle) or stops.
"""

from __future__ import annotations

import math

import numpy as np

from mh_mujoco.sim.grid import FreeSpaceGrid  # pure numpy, like this module
from mh_mujoco.sim.robots import planar_command

SUBMOVE_CELLS = 0.5
"""A sliding move's sub-moves are at most this many grid cells along each axis, so no sub-move
jumps over a blocked cell."""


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
        free_space: FreeSpaceGrid | None = None,
    ):
        """Args:
        num_envs: B.
        num_robots: N.
        bounds: (2, 2) [[xmin, ymin], [xmax, ymax]] of the arena.
        sensitivity_ratio: mu_k / mu_0 (> 0).
        top_speed: v0, the real robot's top speed (m/s).
        dt: the real level's control period (s).
        margin: the bounds are shrunk by this much (the robot radius).
        free_space: where an abstract robot may be ("slide" moves); None: anywhere in the
            bounds (the paper's "free" moves).
        """
        if sensitivity_ratio <= 0 or top_speed <= 0 or dt <= 0:
            raise ValueError("sensitivity_ratio, top_speed and dt must all be > 0")
        bounds = np.asarray(bounds, dtype=np.float64)
        self.low = bounds[0] + margin
        self.high = bounds[1] - margin
        self.dt = dt
        self.step_size = sensitivity_ratio * top_speed * dt
        self.free_space = free_space
        self.submoves = 1
        if free_space is not None:
            self.submoves = max(
                1, math.ceil(self.step_size / (SUBMOVE_CELLS * free_space.resolution))
            )
        self.positions = np.zeros((num_envs, num_robots, 2))
        self.velocities = np.zeros((num_envs, num_robots, 2))

    def reset(self, env_ids: np.ndarray, positions: np.ndarray) -> None:
        """Place the robots of envs `env_ids` (b,) at `positions` (b, N, 2), at rest."""
        self.positions[env_ids] = np.clip(positions, self.low, self.high)
        self.velocities[env_ids] = 0.0

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Move every robot by step_size * u; returns the new (B, N, 2) positions."""
        previous = self.positions
        move = self.step_size * planar_command(actions)
        if self.free_space is None:
            self.positions = np.clip(previous + move, self.low, self.high)
        else:
            self.positions = self._slide(previous, move)
        self.velocities = (self.positions - previous) / self.dt
        return self.positions

    def _slide(self, start: np.ndarray, move: np.ndarray) -> np.ndarray:
        """(B, N, 2) ends of `move`s from `start` that never leave the free space; a robot
        that starts outside it (an anchored re-sync to a real robot pressed against an
        obstacle) moves freely until it is back in."""
        grid = self.free_space
        assert grid is not None
        step = move / self.submoves
        along_x, along_y = step * (1.0, 0.0), step * (0.0, 1.0)
        prefer_x = np.abs(step[..., 0]) >= np.abs(step[..., 1])  # slide along the larger part
        position = start.copy()
        for _ in range(self.submoves):  # a fixed count over all B x N robots at once
            full = np.clip(position + step, self.low, self.high)
            slide_x = np.clip(position + along_x, self.low, self.high)
            slide_y = np.clip(position + along_y, self.low, self.high)
            outside = ~grid.is_free(position)
            take_full = (grid.is_free(full) | outside)[..., None]
            free_x, free_y = grid.is_free(slide_x), grid.is_free(slide_y)
            take_x = (free_x & (prefer_x | ~free_y))[..., None]
            take_y = free_y[..., None]
            position = np.where(
                take_full, full, np.where(take_x, slide_x, np.where(take_y, slide_y, position))
            )
        return position
