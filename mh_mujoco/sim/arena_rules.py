"""The arena rules on geometry: mesh convexity, placement, room and reachability.

`mh_mujoco/sim/arena.py` parses and compiles an arena and checks the file-level rules, calling
`check_convex` on each mesh geom; once the footprints and regions exist it calls
`check_geometry`, which adds the issues of the rules `outside-bounds`, `region-blocked`,
`spawn-room` and `reachable` (docs/ARENAS.md).
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull

from mh_mujoco.sim.arena_types import Arena, Labels, Report
from mh_mujoco.sim.grid import FreeSpaceGrid, free_space_grid, region_mask, signed_distance
from mh_mujoco.sim.robots import ROBOT_RADIUS

SPAWN_CLEARANCE = ROBOT_RADIUS + 0.02
"""Clearance (m) of the free-space grid used by the `region-blocked`, `spawn-room` and
`reachable` rules."""
CONVEX_VOLUME_RATIO = 0.97
"""A mesh whose volume is below this fraction of its convex hull's is non-convex."""
WALL_GAP = ROBOT_RADIUS
"""A wall geom farther than this (m) from the playable rectangle keeps nothing in."""
_MIN_OVERLAP = 1e-6
"""Overlap area (m^2) below which an obstacle counts as outside the bounds."""


def check_geometry(arena: Arena, labels: Labels, report: Report) -> None:
    """Rules `outside-bounds`, then `region-blocked`, `spawn-room` and `reachable`."""
    _check_outside(arena, labels, report)
    grid = free_space_grid(arena, SPAWN_CLEARANCE)
    if _check_room(arena, grid, labels, report):
        _check_reachable(arena, grid, labels, report)


# -- mesh-convex ------------------------------------------------------------------------------
def mesh_volumes(model: mujoco.MjModel, mesh: int) -> tuple[float, float]:
    """Volume of a compiled mesh (from its faces) and of its convex hull, in m^3.

    MuJoCo 4 keeps the file's own faces in `mesh_face` (the hull is stored separately), so the
    face volume is that of the mesh as written.
    """
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    vertices = model.mesh_vert[start : start + count].astype(np.float64)
    start, count = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
    faces = model.mesh_face[start : start + count]
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    volume = abs(np.einsum("fi,fi->f", a, np.cross(b, c)).sum()) / 6.0
    return float(volume), float(ConvexHull(vertices).volume)


def check_convex(model: mujoco.MjModel, geom: int, label: str, report: Report) -> None:
    """Rule `mesh-convex`: MuJoCo collides a mesh through its hull, so it must be convex."""
    mesh = model.geom_dataid[geom]
    volume, hull = mesh_volumes(model, mesh)
    if volume < CONVEX_VOLUME_RATIO * hull:
        report.add(
            "mesh-convex", f"mesh '{model.mesh(mesh).name}' of {label}",
            f"is not convex (volume {volume:.4g} m^3 is {volume / hull:.0%} of its convex "
            "hull's); MuJoCo collides through the hull: split it into convex pieces",
        )  # fmt: skip


# -- outside-bounds --------------------------------------------------------------------------
def _rectangle(bounds: np.ndarray) -> np.ndarray:
    """(4, 2) counter-clockwise corners of a (2, 2) rectangle."""
    (x0, y0), (x1, y1) = bounds
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _clip(polygon: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The part of a convex polygon (P, 2) inside a rectangle (2, 2): (Q, 2), Q = 0 if none."""
    points = polygon
    for axis in (0, 1):
        for sign, limit in ((1.0, bounds[0, axis]), (-1.0, bounds[1, axis])):
            inside = sign * (points[:, axis] - limit) >= 0
            kept = []
            for i in range(len(points)):  # Sutherland-Hodgman against one edge
                j = (i + 1) % len(points)
                if inside[i]:
                    kept.append(points[i])
                if inside[i] != inside[j]:
                    t = (limit - points[i, axis]) / (points[j, axis] - points[i, axis])
                    kept.append(points[i] + t * (points[j] - points[i]))
            points = np.array(kept).reshape(-1, 2)
            if len(points) == 0:
                return points
    return points


def _area(polygon: np.ndarray) -> float:
    """Area (m^2) of a polygon (P, 2); 0 for fewer than 3 points."""
    if len(polygon) < 3:
        return 0.0
    x, y = polygon.T
    return float(abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) / 2)


def _gap(polygon: np.ndarray, bounds: np.ndarray) -> float:
    """Distance (m) from a convex polygon to a rectangle; 0 when they touch or overlap."""
    rectangle = _rectangle(bounds)
    # two disjoint convex polygons are closest at a vertex of one of them
    gap = min(signed_distance(polygon, rectangle).min(), signed_distance(rectangle, polygon).min())
    return max(float(gap), 0.0)


def _span(polygon: np.ndarray) -> str:
    """ "x a..b, y c..d" of a polygon's bounding box."""
    (x0, y0), (x1, y1) = polygon.min(axis=0), polygon.max(axis=0)
    return f"x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f}"


def _check_outside(arena: Arena, labels: Labels, report: Report) -> None:
    """Rule `outside-bounds`: obstacles overlap the playable rectangle, walls touch it."""
    where = f"the bounds are {_span(arena.bounds)}"
    for polygon, label in zip(arena.obstacle_footprints, labels.obstacles, strict=True):
        if _area(_clip(polygon, arena.bounds)) < _MIN_OVERLAP:
            report.add(
                "outside-bounds", label,
                f"lies outside the playable rectangle (its footprint spans {_span(polygon)}; "
                f"{where}), so no robot can meet it: move it inside (check its pos and its "
                "bodies' pos) or delete it",
            )  # fmt: skip
    for polygon, label in zip(arena.wall_footprints, labels.walls, strict=True):
        gap = _gap(polygon, arena.bounds)
        if gap > WALL_GAP:
            report.add(
                "outside-bounds", label,
                f"is {gap:.2f} m outside the playable rectangle (its footprint spans "
                f"{_span(polygon)}; {where}), so it keeps no robot in: put it against an edge "
                f"of the bounds (within {WALL_GAP:g} m) or delete it",
            )  # fmt: skip


# -- region-blocked, spawn-room --------------------------------------------------------------
def _greedy_spread(centres: np.ndarray, spacing: float, wanted: int) -> int:
    """How many of `centres` (N, 2), taken in order, are >= `spacing` apart (up to `wanted`)."""
    chosen: list[np.ndarray] = []
    for point in centres:
        if all(np.hypot(*(point - other)) >= spacing for other in chosen):
            chosen.append(point)
            if len(chosen) == wanted:
                break
    return len(chosen)


def _region_label(names: tuple[str, ...], prefix: str) -> str:
    """The region sites of one kind, or the bounds standing in for them."""
    return ", ".join(f"site '{name}'" for name in names) or f"site 'bounds' (no '{prefix}*' sites)"


def _blocked_message(arena: Arena, grid: FreeSpaceGrid, cells: np.ndarray, labels: Labels) -> str:
    """Why a region with no free cell is unusable: the obstacles that cover it, or the edges."""
    if not cells.any():
        return f"holds no centre of a {grid.resolution:g} m grid cell: enlarge it"
    centres = grid.centre_of(np.argwhere(cells))
    covered = np.zeros(len(centres), dtype=bool)
    culprits = []
    for polygon, label in zip(arena.obstacle_footprints, labels.obstacles, strict=True):
        inside = signed_distance(centres, polygon) <= 0
        if inside.any():
            covered |= inside
            culprits.append(label)
    clearance = (
        f"a robot (radius {ROBOT_RADIUS:g} m) with {SPAWN_CLEARANCE - ROBOT_RADIUS:g} m to spare"
    )
    if not culprits:
        return (
            f"no spot in it has room for {clearance} from the walls and bounds, so it is never "
            "used: move it away from the edges or enlarge it"
        )
    covers, them = ("covers", "it") if len(culprits) == 1 else ("cover", "them")
    return (
        f"{', '.join(culprits)} {covers} {covered.mean():.0%} of it, leaving no spot with room "
        f"for {clearance}, so it is never used: move {them} out of it, or move or enlarge the "
        "region"
    )


def _check_room(arena: Arena, grid: FreeSpaceGrid, labels: Labels, report: Report) -> bool:
    """Rules `region-blocked` (each region has a free cell) and `spawn-room` (4 robots fit,
    4 goals fit); True when both hold."""
    kinds = (
        ("spawn_region", arena.spawn_regions, labels.spawn, 2 * ROBOT_RADIUS + 0.05),
        ("goal_region", arena.goal_regions, labels.goal, 0.3),
    )
    room = True
    for prefix, regions, names, spacing in kinds:
        blocked = 0
        for region, name in zip(regions, names or ("bounds",), strict=True):
            cells = region_mask(grid, region)
            if not (cells & grid.free).any():
                label = f"site '{name}'" if names else _region_label(names, prefix)
                report.add("region-blocked", label, _blocked_message(arena, grid, cells, labels))
                blocked += 1
        room &= blocked == 0
        if blocked == len(regions):
            continue  # nothing left to spawn on; the region-blocked issues say why
        free = grid.free & region_mask(grid, regions)
        if _greedy_spread(grid.centre_of(np.argwhere(free)), spacing, 4) < 4:
            report.add(
                "spawn-room", _region_label(names, prefix),
                f"no free room to spawn: fewer than 4 free spots {spacing:g} m apart, at "
                f"{SPAWN_CLEARANCE:g} m clearance from obstacles, walls and bounds",
            )  # fmt: skip
            room = False
    return room


# -- reachable -------------------------------------------------------------------------------
def _check_reachable(arena: Arena, grid: FreeSpaceGrid, labels: Labels, report: Report) -> None:
    """Rule `reachable`: every free spawn and goal cell is connected to the other regions."""
    spawn = grid.free & region_mask(grid, arena.spawn_regions)
    goal = grid.free & region_mask(grid, arena.goal_regions)
    component, _ = ndimage.label(grid.free, structure=np.ones((3, 3), dtype=bool))
    for name, cells, other, names in (
        ("goal", goal, spawn, labels.goal),
        ("spawn", spawn, goal, labels.spawn),
    ):
        opposite = "spawn" if name == "goal" else "goal"
        stuck = cells & ~np.isin(component, np.unique(component[other]))
        if stuck.any():
            where = grid.centre_of(np.argwhere(stuck)[0])
            report.add(
                "reachable", _region_label(names, f"{name}_region"),
                f"{stuck.sum()} free cells (e.g. x={where[0]:.2f}, y={where[1]:.2f}) cannot "
                f"be reached from the {opposite} regions by a "
                f"robot of radius {SPAWN_CLEARANCE:g} m; widen the passages (>= "
                f"{2 * SPAWN_CLEARANCE:g} m)",
            )  # fmt: skip
