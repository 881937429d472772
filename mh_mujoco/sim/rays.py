"""Range sensing: R horizontal rays per robot, cast in one batched call (`Batch.ray`).

A ray starts at the robot's centre at `SENSOR_HEIGHT` above the floor and runs horizontally,
so it never meets the floor; it stops at the first geom of the groups it sees. The scene
(`sim/scene.py`) puts every robot geom in `ROBOT_GROUP` and every goal marker and visual-only
arena geom in `MARKER_GROUP`, so rays see the arena's obstacles and walls (any other group),
and the other robots too when asked. Readings are distance / max_range, capped at 1 (a miss
or anything farther reads 1).

`tools/experiments/bench_rays.py` measured this against MuJoCo `rangefinder` sensors (which the batch
would evaluate in every physics substep): docs/BENCHMARKS.md.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np

ROBOT_GROUP = 1
"""Geom group of every robot geom (visible by default in MuJoCo's renderers)."""
MARKER_GROUP = 2
"""Geom group of goal markers and the arena's visual-only geoms: never seen by rays."""
SENSOR_HEIGHT = {"point_mass": 0.06, "diff_drive": 0.08}
"""Ray height (m) per robot kind: through the middle of the robot's disc or chassis (the
point mass spans 0.01-0.11 m, the diff-drive chassis 0.045-0.095 m and its wheels 0-0.07 m)."""


def ray_groups(see_robots: bool) -> np.ndarray:
    """(mjNGROUP,) uint8 mask of the geom groups a ray sees."""
    groups = np.ones(mujoco.mjNGROUP, dtype=np.uint8)
    groups[MARKER_GROUP] = 0
    groups[ROBOT_GROUP] = 1 if see_robots else 0
    return groups


def ray_angles(num_rays: int) -> np.ndarray:
    """(R,) ray angles (rad) relative to the robot's heading: evenly spaced from 0."""
    return 2 * np.pi * np.arange(num_rays) / num_rays


def ray_directions(
    num_rays: int, headings: np.ndarray | None, shape: tuple[int, ...]
) -> np.ndarray:
    """(*shape, R, 2) unit world-frame directions of the rays of robots with `headings`
    (shape; None: heading 0)."""
    angles = (
        ray_angles(num_rays) if headings is None else headings[..., None] + ray_angles(num_rays)
    )
    angles = np.broadcast_to(angles, tuple(shape) + (num_rays,))
    return np.stack((np.cos(angles), np.sin(angles)), axis=-1)


def ray_ends(
    positions: np.ndarray, readings: np.ndarray, max_range: float, headings: np.ndarray | None
) -> np.ndarray:
    """(..., N, R, 2) where each ray of robots at `positions` (..., N, 2) ends: its hit, or
    max_range out for a reading of 1 (for drawing them)."""
    directions = ray_directions(readings.shape[-1], headings, positions.shape[:-1])
    return positions[..., None, :] + readings[..., None] * max_range * directions


class RaySensor:
    """Casts the rays of B environments x N robots in one `Batch.ray` call."""

    def __init__(
        self,
        batch: mujoco.batch.Batch,
        *,
        num_rays: int,
        max_range: float,
        height: float,
        robot_bodies: np.ndarray,
    ):
        """Args:
        batch: the real level's batch (its geoms are what the rays meet).
        num_rays: R.
        max_range: metres at which a ray reads 1.
        height: z (m) of every ray.
        robot_bodies: (N,) body id of each robot's base (its own rays ignore its geoms).
        """
        if num_rays < 1 or max_range <= 0:
            raise ValueError("num_rays must be >= 1 and max_range > 0")
        self.batch = batch
        self.num_rays, self.max_range, self.height = num_rays, max_range, height
        self.angles = ray_angles(num_rays)
        self.robot_bodies = np.asarray(robot_bodies, dtype=np.int64)

    def read(
        self,
        positions: np.ndarray,
        headings: np.ndarray | None = None,
        *,
        see_robots: bool = False,
    ) -> np.ndarray:
        """(B, N, R) readings in [0, 1] of rays from `positions` (B, N, 2).

        Args:
            positions: ray origins (a robot's centre, or an abstract robot's position).
            headings: (B, N) yaw the rays turn with (None: the world's +x for ray 0).
            see_robots: rays also stop at robots (each robot's own rays ignore its own body);
                only meaningful at the real robots' own positions.
        """
        b, n = positions.shape[:2]
        r = self.num_rays
        origins = np.empty((b, n, r, 3))
        origins[..., :2] = positions[:, :, None, :]
        origins[..., 2] = self.height
        vectors = np.zeros((b, n, r, 3))
        vectors[..., :2] = ray_directions(self.num_rays, headings, (b, n))
        exclude = -1
        if see_robots:
            exclude = np.broadcast_to(self.robot_bodies[None, :, None], (b, n, r)).reshape(b, -1)
        dist, _ = self.batch.ray(
            origins.reshape(b, n * r, 3),
            vectors.reshape(b, n * r, 3),
            geomgroup=ray_groups(see_robots),
            flg_static=True,
            bodyexclude=exclude,
        )
        dist = dist.reshape(b, n, r)
        return np.where(dist < 0, 1.0, np.minimum(dist / self.max_range, 1.0))
