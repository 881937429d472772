"""The free space of an arena for a disc robot, rasterised on a grid (pure numpy).

Used by the arena rules (`spawn-room`, `reachable`), by spawning, by the heuristic policy and
by the task-length check (`geodesic_distance`: path lengths through free space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from mh_mujoco.sim.arena_types import Arena


@dataclass(frozen=True)
class FreeSpaceGrid:
    """Cells of the bounds where a disc of radius `clearance` fits."""

    origin: np.ndarray
    """(2,) world xy of the centre of cell (0, 0)."""
    resolution: float
    """Metres per cell."""
    free: np.ndarray
    """(H, W) bool indexed [iy, ix]: a disc of radius `clearance` centred at the cell touches no
    obstacle or wall footprint and stays inside the bounds."""
    clearance: float
    """Disc radius (m) the grid was built for."""

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) world xy -> (..., 2) int [iy, ix] of the nearest cell, clipped to the grid."""
        index = np.rint((np.asarray(points, dtype=np.float64) - self.origin) / self.resolution)
        index = index[..., ::-1].astype(np.int64)
        return np.clip(index, 0, np.array(self.free.shape) - 1)

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) world xy -> (...) bool: inside the grid and in a free cell."""
        points = np.asarray(points, dtype=np.float64)
        low = self.origin - self.resolution / 2
        high = low + np.array(self.free.shape[::-1]) * self.resolution
        inside = np.all((points >= low) & (points <= high), axis=-1)
        cells = self.cell_of(points)
        return inside & self.free[cells[..., 0], cells[..., 1]]

    def centre_of(self, cells: np.ndarray) -> np.ndarray:
        """(..., 2) int [iy, ix] -> (..., 2) world xy of the cell centres."""
        return self.origin + np.asarray(cells)[..., ::-1] * self.resolution


def free_space_grid(arena: Arena, clearance: float, resolution: float = 0.05) -> FreeSpaceGrid:
    """Rasterise the free space of an arena for a disc robot.

    Args:
        arena: a loaded arena.
        clearance: disc radius in metres (e.g. `ROBOT_RADIUS` plus a margin).
        resolution: cell size in metres.

    Returns:
        The grid over the bounds; cell centres start half a cell inside the lower corner.
    """
    low, high = arena.bounds
    shape = np.maximum(np.floor((high - low) / resolution + 1e-9).astype(np.int64), 1)
    origin = low + resolution / 2
    xs = origin[0] + resolution * np.arange(shape[0])
    ys = origin[1] + resolution * np.arange(shape[1])
    centres = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1).reshape(-1, 2)
    free = np.all((centres - clearance >= low) & (centres + clearance <= high), axis=-1)
    for polygon in arena.obstacle_footprints + arena.wall_footprints:
        candidates = np.flatnonzero(free)
        distance = signed_distance(centres[candidates], polygon)
        free[candidates[distance <= clearance]] = False
    return FreeSpaceGrid(
        origin=origin, resolution=resolution, free=free.reshape(shape[1], shape[0]),
        clearance=clearance,
    )  # fmt: skip


def signed_distance(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Signed distance from points to a convex polygon (negative inside).

    Args:
        points: (N, 2) query points.
        polygon: (P, 2) convex polygon, counter-clockwise.

    Returns:
        (N,) distances in metres.
    """
    start = polygon
    edge = np.roll(polygon, -1, axis=0) - start  # (P, 2)
    offset = points[:, None, :] - start[None]  # (N, P, 2)
    length2 = np.maximum(np.einsum("pi,pi->p", edge, edge), 1e-18)
    t = np.clip(np.einsum("npi,pi->np", offset, edge) / length2, 0.0, 1.0)
    nearest = offset - t[..., None] * edge
    distance = np.sqrt(np.einsum("npi,npi->np", nearest, nearest).min(axis=1))
    cross = edge[None, :, 0] * offset[..., 1] - edge[None, :, 1] * offset[..., 0]
    inside = np.all(cross >= 0.0, axis=1)
    return np.where(inside, -distance, distance)


def free_graph(grid: FreeSpaceGrid) -> tuple[np.ndarray, csr_matrix]:
    """The free cells as a graph: 8-connected, each edge weighted by its length (m).

    Returns:
        (H, W) int64 node index of each free cell (-1 where blocked), and the (F, F) sparse
        graph of the F free cells, each undirected edge stored once (use `directed=False`).
    """
    free = grid.free
    count = int(free.sum())
    index = np.full(free.shape, -1, dtype=np.int64)
    index[free] = np.arange(count)
    rows, cols, costs = [], [], []
    height, width = free.shape
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):  # each neighbour pair once
        a = index[: height - dy, max(0, -dx) : width - max(0, dx)]
        b = index[dy:, max(0, dx) : width - max(0, -dx)]
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
        costs.append(np.full(int(both.sum()), grid.resolution * float(np.hypot(dy, dx))))
    edges = (np.concatenate(rows), np.concatenate(cols))
    graph = coo_matrix((np.concatenate(costs), edges), shape=(count, count)).tocsr()
    return index, graph


def geodesic_distance(grid: FreeSpaceGrid, sources: np.ndarray) -> np.ndarray:
    """Shortest path length (m) through free cells from the nearest source cell.

    Paths move between 8-connected free cells (a step costs its centre-to-centre length), so
    they are at most about 8 % longer than the true shortest paths. One Dijkstra run from all
    sources at once: a few milliseconds on a 100 x 100 grid.

    Args:
        grid: the free-space grid.
        sources: (H, W) bool, the cells to measure from; only free ones count.

    Returns:
        (H, W) float64 distances; inf at blocked cells and where no source can be reached.
    """
    index, graph = free_graph(grid)
    distance = np.full(grid.free.shape, np.inf)
    starts = index[np.asarray(sources, dtype=bool) & grid.free]
    if len(starts):
        distance[grid.free] = dijkstra(graph, directed=False, indices=starts, min_only=True)
    return distance


def region_mask(grid: FreeSpaceGrid, regions: np.ndarray) -> np.ndarray:
    """(H, W) bool: cells whose centre lies inside any of `regions` (R, 2, 2)."""
    height, width = grid.free.shape
    cells = np.stack(np.meshgrid(np.arange(height), np.arange(width), indexing="ij"), axis=-1)
    centres = grid.centre_of(cells)[:, :, None, :]  # (H, W, 1, 2)
    regions = np.asarray(regions, dtype=np.float64).reshape(-1, 2, 2)
    inside = (centres >= regions[:, 0] - 1e-9) & (centres <= regions[:, 1] + 1e-9)
    return np.all(inside, axis=-1).any(axis=-1)


__all__ = [
    "FreeSpaceGrid",
    "free_graph",
    "free_space_grid",
    "geodesic_distance",
    "region_mask",
    "signed_distance",
]
