"""Scripted policies: `random` and `heuristic` (the test oracle that proves arenas solvable).

The heuristic runs on the flat env (one level, the real robots against the task goals):
1. at reset it computes, for every env and goal, a geodesic distance field on the arena's
   free-space grid (8-connected relaxation, vectorised over all B x M fields at once);
2. it assigns robots to goals by the permutation that minimises the longest geodesic
   distance (ties: the sum), over all B envs at once;
3. each step a robot heads to the lowest-field cell of a 7x7 window around it (so it goes
   round obstacles), and near its goal switches to a PD law that stops on it.

A differential drive cannot move sideways, so it is steered by pure pursuit instead: it aims at
the farthest of a few such downhill hops that it sees in a straight line through free space,
turns at a rate proportional to its heading error less a yaw-rate damping term (no overshoot),
drives forward only when roughly facing its aim, slows on its goal and stops there.
"""

from __future__ import annotations

import itertools

import numpy as np

from mh_mujoco.env import HierarchyEnv
from mh_mujoco.sim.grid import free_space_grid
from mh_mujoco.sim.robots import command_from_velocity

POLICIES = ("random", "heuristic")
NAV_MARGIN = 0.03  # m of free space the heuristic keeps from obstacles, beyond the radius
NAV_MARGIN_DIFF_DRIVE = 0.07  # a diff-drive cannot strafe, so it cuts corners: keep more room
FINAL_APPROACH = 0.35  # m of geodesic distance below which the robot aims straight at the goal
# differential-drive pure pursuit (tuned on the shipped diff-drive tasks)
PURSUIT_HOPS = 6  # downhill hops (<= 0.21 m each) looked along for the aim point
PURSUIT_SAMPLES = 9  # points checked on the line to a candidate aim point (all must be free)
TURN_RATE_GAIN = 10.0  # rad/s of turn rate per rad of heading error
YAW_DAMPING = 0.3  # s: turn rate taken off per rad/s of measured yaw rate
TURN_IN_PLACE = 1.2  # rad of heading error above which the robot only turns
GOAL_SPEED_GAIN = 4.0  # 1/s: forward speed per m to the goal on the final approach
STOP_RADIUS = 0.03  # m from its goal within which the robot stands still


class RandomPolicy:
    """Uniform actions in [0, 1]^5 at every level, from a passed Generator."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def reset(self, env: HierarchyEnv) -> None:
        """Nothing to plan."""

    def act(self, env: HierarchyEnv) -> np.ndarray:
        """(B, N, 5) actions for the acting level."""
        return self.rng.uniform(size=(env.num_envs, env.num_robots, env.action_dim))


def _relax(
    fields: np.ndarray,
    blocked: np.ndarray,
    resolution: float,
    iterations: int,
    first_arrival: bool = False,
) -> None:
    """In place: chamfer relaxation of padded (F, H+2, W+2) fields, never into `blocked`.

    With first_arrival, a cell keeps the first finite value it gets (a wavefront, no updates).
    """
    height, width = fields.shape[1] - 2, fields.shape[2] - 2
    steps = [
        (dy, dx, resolution * float(np.hypot(dy, dx)))
        for dy in (-1, 0, 1)
        for dx in (-1, 0, 1)
        if dy or dx
    ]
    inner = (slice(None), slice(1, -1), slice(1, -1))
    for _ in range(iterations):
        current = fields[inner]
        best = current.copy()
        for dy, dx, cost in steps:
            np.minimum(
                best, fields[:, 1 + dy : height + 1 + dy, 1 + dx : width + 1 + dx] + cost, out=best
            )
        best[:, blocked] = np.inf
        if first_arrival:
            best = np.where(np.isfinite(current), current, best)
        if np.array_equal(best, current):
            return
        fields[inner] = best


def geodesic_fields(
    free: np.ndarray, sources: np.ndarray, resolution: float, spill: int = 8
) -> np.ndarray:
    """Distance (m) along free cells from each source cell, by chamfer relaxation.

    Blocked cells within `spill` cells of free space get the distance of a way out through
    the nearest free cell, so a robot pushed into an obstacle's margin still knows where to go.

    Args:
        free: (H, W) bool free cells.
        sources: (F, 2) int [iy, ix] source cell of each field.
    Returns:
        (F, H, W) float64 distances; inf where unreachable.
    """
    height, width = free.shape
    fields = np.full((len(sources), height + 2, width + 2), np.inf)  # padded with inf
    fields[np.arange(len(sources)), sources[:, 0] + 1, sources[:, 1] + 1] = 0.0
    _relax(fields, ~free, resolution, 2 * (height + width))
    _relax(fields, np.zeros_like(free), resolution, spill, first_arrival=True)
    return fields[:, 1:-1, 1:-1]


def assign_goals(distances: np.ndarray) -> np.ndarray:
    """(B, N, M) robot-goal distances -> (B, N) goal index of each robot (-1: none).

    Minimises the largest distance over injective assignments (then their sum); with more
    robots than goals the spare robots get -1, with more goals than robots some goals stay free.
    """
    b, n, m = distances.shape
    finite = np.where(np.isfinite(distances), distances, 1e6)
    if n >= m:  # choose an ordered set of m robots, one per goal
        orders = np.array(list(itertools.permutations(range(n), m)))  # (P, m) robot of goal j
        cost = finite[:, orders, np.arange(m)]  # (B, P, m)
        best = np.argmin(cost.max(-1) * 1e3 + cost.sum(-1), axis=-1)
        assignment = np.full((b, n), -1, dtype=np.int64)
        rows = np.repeat(np.arange(b), m)
        assignment[rows, orders[best].reshape(-1)] = np.tile(np.arange(m), b)
        return assignment
    orders = np.array(list(itertools.permutations(range(m), n)))  # (P, n) goal of robot i
    cost = finite[:, np.arange(n), orders]  # (B, P, n)
    best = np.argmin(cost.max(-1) * 1e3 + cost.sum(-1), axis=-1)
    return orders[best]


class HeuristicPolicy:
    """Assignment + obstacle-aware steering on the flat env (see the module docstring)."""

    def __init__(
        self,
        env: HierarchyEnv,
        window: int = 3,
        gain: float = 3.0,
        damping: float = 0.3,
        cruise_fraction: float = 0.75,
        tracking: float = 1.5,
    ):
        if env.num_levels != 1:
            raise ValueError(
                "the heuristic drives the real robots directly: use make_env(..., flat=True)"
            )
        margin = NAV_MARGIN_DIFF_DRIVE if env.scene.robot.free_joint else NAV_MARGIN
        self.grid = free_space_grid(env.arena, clearance=env.scene.robot.radius + margin)
        offsets = np.arange(-window, window + 1)
        dy, dx = np.meshgrid(offsets, offsets, indexing="ij")
        keep = (dy != 0) | (dx != 0)
        self.offsets = np.stack((dy[keep], dx[keep]), axis=-1)  # (W, 2)
        # velocity overdrive suits a force-driven point mass; a diff-drive's command is already
        # a velocity (its wheel servos track it), so it gets none
        self.tracking = 0.0 if env.scene.robot.free_joint else tracking
        self.gain, self.damping = gain, damping
        self.robot = env.scene.robot
        self.top_speed = env.scene.robot.top_speed(env.task.levels[0].sensitivity)
        self.cruise_speed = cruise_fraction * self.top_speed

    def reset(self, env: HierarchyEnv) -> None:
        """Plan for the env's new goals: distance fields and the robot-goal assignment."""
        b, m = env.goals.shape[:2]
        goal_cells = self.grid.cell_of(env.goals).reshape(-1, 2)
        self.fields = geodesic_fields(self.grid.free, goal_cells, self.grid.resolution)
        self.fields = self.fields.reshape(b, m, *self.grid.free.shape)
        robot_cells = self.grid.cell_of(env.real.positions())  # (B, N, 2)
        rows = np.arange(b)[:, None, None]
        dist = self.fields[
            rows, np.arange(m)[None, None, :], robot_cells[..., 0:1], robot_cells[..., 1:2]
        ]
        self.assignment = assign_goals(dist)  # (B, N)

    def _downhill(self, cells: np.ndarray, goal_index: np.ndarray) -> np.ndarray:
        """(B, N, 2) the lowest-field cell of each robot's window around `cells` (B, N, 2)."""
        b = cells.shape[0]
        height, width = self.grid.free.shape
        around = cells[:, :, None, :] + self.offsets  # (B, N, W, 2)
        around[..., 0] = np.clip(around[..., 0], 0, height - 1)
        around[..., 1] = np.clip(around[..., 1], 0, width - 1)
        field = self.fields[
            np.arange(b)[:, None, None], goal_index[..., None], around[..., 0], around[..., 1]
        ]
        # steer by free cells only: a blocked cell's value may come from across a thin wall
        field_free = np.where(self.grid.free[around[..., 0], around[..., 1]], field, np.inf)
        field = np.where(np.isfinite(field_free).any(-1, keepdims=True), field_free, field)
        return np.take_along_axis(around, field.argmin(-1)[..., None, None], axis=2)[:, :, 0]

    def act(self, env: HierarchyEnv) -> np.ndarray:
        """(B, N, 5) actions for the real robots."""
        if self.robot.free_joint:
            return self._act_diff_drive(env)
        positions, velocities = env.real.positions(), env.real.velocities()
        b, n = positions.shape[:2]
        goal_index = np.maximum(self.assignment, 0)
        goals = env.goals[np.arange(b)[:, None], goal_index]  # (B, N, 2)
        cells = self.grid.cell_of(positions)  # (B, N, 2)
        here = self.fields[np.arange(b)[:, None], goal_index, cells[..., 0], cells[..., 1]]
        best = self._downhill(cells, goal_index)
        heading = self.grid.centre_of(best) - positions
        heading /= np.maximum(np.linalg.norm(heading, axis=-1, keepdims=True), 1e-9)
        cruise = self.cruise_speed * heading
        to_goal = goals - positions
        final = here < FINAL_APPROACH
        approach = self.gain * to_goal - self.damping * velocities
        speed = np.linalg.norm(approach, axis=-1, keepdims=True)
        approach *= np.minimum(1.0, self.cruise_speed / np.maximum(speed, 1e-9))
        desired = np.where(final[..., None], approach, cruise)
        desired[self.assignment < 0] = 0.0
        # track the desired velocity: overdrive by the velocity error (the robot lags by ~0.4 s)
        command = desired + self.tracking * (desired - velocities)
        return command_from_velocity(command, self.top_speed)

    def _aim_points(self, positions: np.ndarray, goal_index: np.ndarray) -> np.ndarray:
        """(B, N, 2) pure-pursuit aim: the farthest of PURSUIT_HOPS downhill hops that the
        robot sees along a straight line of free cells (at least the first hop)."""
        cells = self.grid.cell_of(positions)
        fractions = np.linspace(0.0, 1.0, PURSUIT_SAMPLES + 1)[1:]
        aim, seen = None, np.ones(positions.shape[:2], dtype=bool)
        for _ in range(PURSUIT_HOPS):
            cells = self._downhill(cells, goal_index)
            point = self.grid.centre_of(cells)
            if aim is None:
                aim = point
                continue
            line = positions[..., None, :] + fractions[:, None] * (point - positions)[..., None, :]
            seen &= self.grid.is_free(line).all(axis=-1)  # once hidden, later hops are too
            aim = np.where(seen[..., None], point, aim)
        return aim

    def _act_diff_drive(self, env: HierarchyEnv) -> np.ndarray:
        """(B, N, 5) actions: pure pursuit with a damped turn rate (see the module docstring)."""
        positions = env.real.positions()
        b = positions.shape[0]
        goal_index = np.maximum(self.assignment, 0)
        goals = env.goals[np.arange(b)[:, None], goal_index]  # (B, N, 2)
        cells = self.grid.cell_of(positions)
        final = self.fields[np.arange(b)[:, None], goal_index, cells[..., 0], cells[..., 1]]
        final = final < FINAL_APPROACH
        aim = np.where(final[..., None], goals, self._aim_points(positions, goal_index))
        yaw = env.real.headings()
        ahead = np.stack((np.cos(yaw), np.sin(yaw)), axis=-1)
        left = np.stack((-np.sin(yaw), np.cos(yaw)), axis=-1)
        to_aim = aim - positions
        error = np.arctan2((to_aim * left).sum(-1), (to_aim * ahead).sum(-1))
        # the free joint's angular velocity z (its body frame's z: the robot stays upright)
        yaw_rate = env.real.qvel[:, env.scene.qvel_xy[:, 0] + 5]
        max_turn = self.robot.turn_gain  # the env's turn rate at a full command
        turn = np.clip(TURN_RATE_GAIN * error - YAW_DAMPING * yaw_rate, -max_turn, max_turn)
        forward = self.cruise_speed * np.cos(error).clip(0.0, 1.0) ** 2
        forward[np.abs(error) > TURN_IN_PLACE] = 0.0
        distance = np.linalg.norm(goals - positions, axis=-1)
        forward = np.where(final, np.minimum(forward, GOAL_SPEED_GAIN * distance), forward)
        still = (final & (distance < STOP_RADIUS)) | (self.assignment < 0)
        forward[still], turn[still] = 0.0, 0.0
        # the world-frame command whose forward and turn parts (robots.diff_drive_controls)
        # are these: u = v / v0 * heading + w / k * its left normal
        u = (forward / self.top_speed)[..., None] * ahead + (turn / max_turn)[..., None] * left
        u /= np.maximum(1.0, np.abs(u).max(axis=-1, keepdims=True))  # each axis within [-1, 1]
        return command_from_velocity(u * self.top_speed, self.top_speed)


def scripted_env_policy(task, policy_name: str, num_envs: int, seed: int):
    """(env, policy): a scripted policy and the flat env of `task` it drives.

    Raises:
        ValueError: an unknown policy name (valid: POLICIES).
    """
    from mh_mujoco.env import make_env

    if policy_name not in POLICIES:
        raise ValueError(f"unknown policy {policy_name!r}; valid: {', '.join(POLICIES)}")
    env = make_env(task, num_envs=num_envs, seed=seed, flat=True)
    if policy_name == "heuristic":
        return env, HeuristicPolicy(env)
    return env, RandomPolicy(np.random.default_rng(seed))
