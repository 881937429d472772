"""RealLevel: B environments of one scene stepped together by `mujoco.batch.Batch`.

All arrays have leading dims (B, N, ...): B environments, N robots. The hot path (`step`) is
numpy gathers and scatters over bound batch fields plus one batched C call
(`Batch.rollout`, which records the contact sensors of every substep); there is no Python loop
over environments or robots.

Contacts are counted in any substep of a real step: a robot that touches an obstacle or another
robot in substep 1, 2, 3, 4 or 5 and is clear of it at the end of the step is still counted.
Substep k's contacts are those MuJoCo detects at the state the substep starts from (as in
`mj_step`), so the state at the end of a real step is counted in the next one, never twice
(and an episode's final state, followed by a reset, in none).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from mh_mujoco.sim.arena_types import Arena
from mh_mujoco.sim.grid import FreeSpaceGrid, free_space_grid, region_mask
from mh_mujoco.sim.robots import (
    check_actions,
    diff_drive_controls,
    planar_command,
    point_mass_controls,
)
from mh_mujoco.sim.scene import HIDDEN_Z, Scene

SPAWN_MARGIN = 0.04  # m of free space kept around a spawned robot, beyond its radius
DIVERGED_SPEED = 100.0  # m/s (or rad/s): far beyond any robot's top speed
NUM_WARNINGS = int(mujoco.mjtWarning.mjNWARNING)
# Any warning is a fault: a diverging state (BADQPOS, BADQVEL, BADQACC), which MuJoCo resets,
# or a full contact or constraint buffer; `Batch.rollout` also stops stepping a simulation
# whose warning counters rise, so that env ran fewer than its substeps.


@dataclass(frozen=True)
class RealStep:
    """What one real step observed, per environment and robot.

    Attributes:
        positions: (B, N, 2) planar positions (m).
        velocities: (B, N, 2) planar velocities (m/s).
        robot_contacts: (B, N) int, how many other robots robot i touches in any substep of
            the step.
        obstacle_contacts: (B, N) bool, robot i touches an obstacle in any substep.
        faults: (B,) bool, the env's physics diverged in this step (MuJoCo raised or warned of
            an unstable state, or the state is non-finite or far out of the arena); its robots
            must be re-spawned before the next step (HierarchyEnv does it).
    """

    positions: np.ndarray
    velocities: np.ndarray
    robot_contacts: np.ndarray
    obstacle_contacts: np.ndarray
    faults: np.ndarray


def sample_separated(
    rng: np.random.Generator,
    candidates: np.ndarray,
    shape: tuple[int, int],
    min_separation: float,
    jitter: float,
    max_rounds: int = 200,
) -> np.ndarray:
    """Sample (b, n) points from `candidates` (C, 2) with pairwise distance >= min_separation.

    Rejection in rounds over all environments at once: each round redraws only the points
    that conflict with an earlier point of the same environment.

    Raises:
        ValueError: when no valid sample was found in `max_rounds` rounds.
    """
    b, n = shape
    if len(candidates) == 0:
        raise ValueError("no free cell to sample from")

    def draw(count: int) -> np.ndarray:
        picks = candidates[rng.integers(len(candidates), size=count)]
        return picks + rng.uniform(-jitter, jitter, size=(count, 2))

    points = draw(b * n).reshape(b, n, 2)
    earlier = np.tril(np.ones((n, n), dtype=bool), k=-1)  # [i, j]: j is before i
    for _ in range(max_rounds):
        gaps = np.linalg.norm(points[:, :, None] - points[:, None, :], axis=-1)
        conflict = ((gaps < min_separation) & earlier).any(axis=2)  # (b, n)
        if not conflict.any():
            return points
        points[conflict] = draw(int(conflict.sum()))
    raise ValueError(f"could not place {n} points {min_separation} m apart in {max_rounds} rounds")


class RealLevel:
    """The real robots of B environments."""

    def __init__(
        self,
        scene: Scene,
        arena: Arena,
        *,
        num_envs: int,
        mu0: float,
        substeps: int,
        num_robots: int,
        num_goals: int,
        nthread: int = 0,
    ):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.scene, self.arena = scene, arena
        self.num_envs, self.num_robots, self.num_goals = num_envs, num_robots, num_goals
        self.mu0, self.substeps = mu0, substeps
        self.batch = mujoco.batch.Batch(scene.model, nsim=num_envs, nthread=nthread)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.mocap_pos = self.batch.bind("mocap_pos")
        self.sensordata = self.batch.bind("sensordata")
        self.xpos = self.batch.bind("xpos")
        self.xquat = self.batch.bind("xquat")
        self._warning_counts = self.batch.warning[:, :NUM_WARNINGS, 1].copy()
        # the contact sensors of every substep, (B, substeps, nsensordata), recorded in place
        self._records = {
            "sensordata": np.zeros((num_envs, substeps, scene.model.nsensordata)),
        }
        self._robot_contacts = np.zeros((num_envs, num_robots), dtype=np.int64)
        self._obstacle_contacts = np.zeros((num_envs, num_robots), dtype=bool)
        radius = scene.robot.radius
        self.grid: FreeSpaceGrid = free_space_grid(arena, clearance=radius + SPAWN_MARGIN)
        free = self.grid.free
        self._spawn_cells = self.grid.centre_of(
            np.argwhere(free & region_mask(self.grid, arena.spawn_regions))
        )
        self._goal_cells = self.grid.centre_of(
            np.argwhere(free & region_mask(self.grid, arena.goal_regions))
        )
        # contact flags: (N, N) pair addresses and (N,) obstacle addresses into sensordata
        self._pair_adr = np.where(scene.contact_robot < 0, 0, scene.contact_robot)
        self._pair_valid = scene.contact_robot >= 0
        self._obstacle_adr = np.where(scene.contact_obstacle < 0, 0, scene.contact_obstacle)
        self._has_obstacles = bool((scene.contact_obstacle >= 0).any())

    # -- reset ---------------------------------------------------------------------------------
    def sample_spawns(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """(count, N, 2) robot positions on free space in the spawn regions, no overlaps."""
        return sample_separated(
            rng,
            self._spawn_cells,
            (count, self.num_robots),
            2 * self.scene.robot.radius + SPAWN_MARGIN,
            jitter=0.25 * self.grid.resolution,
        )

    def sample_goals(
        self, rng: np.random.Generator, count: int, min_separation: float
    ) -> np.ndarray:
        """(count, M, 2) goal positions a robot can stand on, in the goal regions."""
        return sample_separated(
            rng,
            self._goal_cells,
            (count, self.num_goals),
            min_separation,
            jitter=0.25 * self.grid.resolution,
        )

    def reset(
        self,
        env_ids: np.ndarray,
        positions: np.ndarray,
        goals: np.ndarray,
        headings: np.ndarray | None = None,
    ) -> None:
        """Reset envs `env_ids` (b,): robots at rest at `positions` (b, N, 2), goal markers at
        `goals` (b, M, 2); diff-drive robots face `headings` (b, N) radians (0 when None)."""
        env_ids = np.asarray(env_ids, dtype=np.int64)
        self.batch.reset(env_ids, stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        scene = self.scene
        rows = env_ids[:, None, None]
        self.qpos[rows, scene.qpos_xy[None]] = positions
        if scene.robot.free_joint:
            yaw = np.zeros(positions.shape[:2]) if headings is None else headings
            quat = np.stack((np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)), axis=-1)
            self.qpos[rows, scene.qpos_quat[None, :, None] + np.arange(4)] = quat
            self.qpos[env_ids[:, None], scene.qpos_root[None] + 2] = scene.spawn_height
        self.qvel[env_ids] = 0.0
        self.ctrl[env_ids] = 0.0
        mocap = np.full((len(env_ids), self.mocap_pos.shape[1], 3), 0.0)
        mocap[..., 2] = HIDDEN_Z
        mocap[:, scene.goal_mocap, :2] = goals
        mocap[:, scene.goal_mocap, 2] = 0.06
        self.mocap_pos[env_ids] = mocap
        self.batch.forward(env_ids)
        counts = self.batch.warning[:, :NUM_WARNINGS, 1]
        self._warning_counts[env_ids] = counts[env_ids]
        self._robot_contacts[env_ids] = 0
        self._obstacle_contacts[env_ids] = False

    # -- step ----------------------------------------------------------------------------------
    def headings(self) -> np.ndarray:
        """(B, N) yaw of each robot (0 for point masses, which do not turn)."""
        if not self.scene.robot.free_joint:
            return np.zeros((self.num_envs, self.num_robots))
        q = self.qpos[:, self.scene.qpos_quat[:, None] + np.arange(4)]  # (B, N, 4) wxyz
        w, x, y, z = np.moveaxis(q, -1, 0)
        return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def positions(self) -> np.ndarray:
        """(B, N, 2) planar positions."""
        return self.qpos[:, self.scene.qpos_xy]

    def velocities(self) -> np.ndarray:
        """(B, N, 2) planar velocities."""
        return self.qvel[:, self.scene.qvel_xy]

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """(B, N) robot-contact counts and (B, N) obstacle-contact flags of the last real step,
        each contact counted when it occurs in any of the step's substeps (zero after a reset)."""
        return self._robot_contacts.copy(), self._obstacle_contacts.copy()

    def _count_contacts(self, sensordata: np.ndarray) -> None:
        """Contacts of the last step from (B, substeps, nsensordata) per-substep sensors."""
        if self._pair_valid.any():
            found = (sensordata[:, :, self._pair_adr] > 0).any(axis=1)  # (B, N, N)
            self._robot_contacts = (found & self._pair_valid).sum(axis=2)
        if self._has_obstacles:
            self._obstacle_contacts = (sensordata[:, :, self._obstacle_adr] > 0).any(axis=1)

    def step(self, actions: np.ndarray) -> RealStep:
        """Apply (B, N, 5) actions for one control period (`substeps` MuJoCo steps)."""
        actions = check_actions(actions, self.num_envs, self.num_robots)
        u = planar_command(actions)
        if self.scene.robot.free_joint:
            controls = diff_drive_controls(u, self.headings(), self.scene.robot, self.mu0)
        else:
            controls = point_mass_controls(u, self.mu0)
        self.ctrl[:, self.scene.ctrl] = controls
        faults = np.zeros(self.num_envs, dtype=bool)
        sensordata = self._records["sensordata"]
        try:
            # one batched call, as `step(nstep=substeps)` (the same states), that also records
            # the sensors of every substep, so a contact in any substep is seen
            self.batch.rollout(self.substeps, record=("sensordata",), out=self._records)
        except mujoco.batch.SimulationError as error:  # those envs kept their previous state
            faults[error.ids] = True
            sensordata[error.ids] = 0.0  # their records were not written
        faults |= self.diverged()
        self._count_contacts(sensordata)
        robot, obstacle = self.contacts()
        return RealStep(self.positions(), self.velocities(), robot, obstacle, faults)

    def diverged(self) -> np.ndarray:
        """(B,) bool: a MuJoCo warning since the last check, or a non-finite, too fast or
        out-of-arena state. (MuJoCo resets a diverging simulation itself and warns.)"""
        counts = self.batch.warning[:, :NUM_WARNINGS, 1].copy()
        warned = (counts > self._warning_counts).any(axis=1)
        self._warning_counts = counts
        positions = self.positions()
        low, high = self.arena.bounds
        bad_state = (
            ~np.isfinite(self.qpos).all(axis=1)
            | ~np.isfinite(self.qvel).all(axis=1)
            | (np.abs(self.qvel) > DIVERGED_SPEED).any(axis=1)
            | ((positions < low - 1.0) | (positions > high + 1.0)).any(axis=(1, 2))
        )
        return warned | bad_state

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(B, nbody, 3) positions and (B, nbody, 4) quaternions of every body (for rendering),
        as of the last substep's kinematics."""
        return self.xpos.copy(), self.xquat.copy()
