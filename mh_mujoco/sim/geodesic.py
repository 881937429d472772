"""Path-length (geodesic) robot-goal distances for the "geodesic" goal distance of the reward
(`RewardSpec.goal_distance`, docs/MODEL.md).

A robot's distance to a goal is its straight-line distance plus the detour that obstacles force
on it:  d = |p - g| + detour(p),  detour = max(0, G(c) - OCTILE_BOUND |c - s|),  G the shortest
8-connected path length through the free-space grid's cells from the goal's cell s to the
robot's cell c (cell centres). Where the
straight line is free, G is at most OCTILE_BOUND times the straight-line distance (the worst
ratio of an 8-connected path to the straight line), so d is then exactly the Euclidean distance:
precise near the goal and the same reward as the paper's where nothing is in the way. Behind
an obstacle d grows with the way round it, so the reward falls along the path a robot must take.
The detour is interpolated bilinearly between cell centres, so d is continuous, and fades out
within NEAR_GOAL of the goal, so d is 0 exactly there.

Fields G are computed once per goal cell with scipy's Dijkstra (about 1-2 ms each on the
80 x 80 grid of a 4 x 4 m arena) and cached for the env's lifetime (25.6 KB each, float32), so
after the first resets a reset costs a table lookup. Any point can be a goal (`to`, `descent`:
the subgoals of the "path" subgoal view and the "geodesic" subgoal distance); at most every
free cell gets a field (about 100 MB for the shipped arenas). Cells that the clearance blocks (a robot
grazing a wall is in one) take the value of their nearest free cell plus the way to it.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse.csgraph import dijkstra

from mh_mujoco.sim.grid import FreeSpaceGrid, free_graph

OCTILE_BOUND = float(np.sqrt(4.0 - 2.0 * np.sqrt(2.0)))
"""max over directions of (8-connected path length) / (straight-line length): 1.0824."""
NEAR_GOAL = 0.25
"""m: within this straight-line distance of a goal the detour fades out linearly (weight
|p - g| / NEAR_GOAL), so d is 0 exactly at the goal and the success radius sees a Euclidean
bowl; the grid's cells near a goal that lies by an obstacle would otherwise add up to a few cm."""


class GoalDistance:
    """Batched geodesic robot-goal distances on one free-space grid (see the module docstring)."""

    def __init__(self, grid: FreeSpaceGrid, max_cached_mb: float | None = None):
        """Args: grid: the arena's free-space grid; max_cached_mb: a cap on the cached fields
        (None: none; at most every free cell's field). Over it, the cache is emptied at the
        next `set_goals` and refilled as goals come: distances never change, only the time
        spent recomputing fields (a run that meets many arenas keeps its memory bounded)."""
        self.grid = grid
        height, width = grid.free.shape
        self._index, self._graph = free_graph(grid)
        # each cell's nearest free cell (itself when free) and the metres to it
        gap, nearest = distance_transform_edt(~grid.free, return_indices=True)
        self._nearest_free = self._index[nearest[0], nearest[1]].reshape(-1)  # node per cell
        self._cell_of_node = np.flatnonzero(grid.free.reshape(-1))  # free_graph's node order
        self._gap = (gap * grid.resolution).reshape(-1).astype(np.float32)
        centres = grid.centre_of(
            np.stack(np.meshgrid(np.arange(height), np.arange(width), indexing="ij"), -1)
        )
        self._centres = centres.reshape(-1, 2)  # (H*W, 2)
        diagonal = float(np.hypot(height, width) * grid.resolution)
        self._unreachable = 2.0 * diagonal  # the path length given where no path exists
        self._row_of_node = np.full(int(grid.free.sum()), -1, dtype=np.int64)
        self._fields = np.zeros((0, height * width), np.float32)  # rows [0, _cached) are used
        self._cached = 0
        row_bytes = height * width * 4
        self._max_rows = (
            None if max_cached_mb is None else max(1, int(max_cached_mb * 2**20 // row_bytes))
        )
        self._goal_rows: np.ndarray | None = None
        self._goals: np.ndarray | None = None

    def _field_rows(self, nodes: np.ndarray) -> np.ndarray:
        """Rows of the cache for free-graph source nodes, computing the missing fields."""
        missing = np.unique(nodes[self._row_of_node[nodes] < 0])
        if len(missing):
            along = dijkstra(self._graph, directed=False, indices=missing)  # (k, free nodes)
            along = np.where(np.isfinite(along), along, self._unreachable)
            # every cell: its nearest free cell's path length plus the gap to that cell
            fields = along[:, self._nearest_free] + self._gap[None, :]
            needed = self._cached + len(missing)
            if needed > len(self._fields):  # grow by doubling: subgoal fields come a few at a time
                size = (max(needed, 2 * len(self._fields)), self._fields.shape[1])
                grown = np.zeros(size, np.float32)
                grown[: self._cached] = self._fields[: self._cached]
                self._fields = grown
            self._fields[self._cached : needed] = fields
            self._row_of_node[missing] = self._cached + np.arange(len(missing))
            self._cached = needed
        return self._row_of_node[nodes]

    def _goal_fields(self, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, M, 2) goals -> (T, M) cache rows of their fields and (T, M, 2) the centres of
        their source cells (a goal in a blocked cell: its nearest free cell)."""
        cells = self.grid.cell_of(goals)  # (T, M, 2)
        flat = cells[..., 0] * self.grid.free.shape[1] + cells[..., 1]
        nodes = self._nearest_free[flat]
        rows = self._field_rows(nodes.reshape(-1)).reshape(nodes.shape)
        return rows, self._centres[self._cell_of_node[nodes]]

    def set_goals(self, goals: np.ndarray) -> None:
        """(B, M, 2) the goals of the episodes that start (call at every reset)."""
        if self._max_rows is not None and self._cached > self._max_rows:
            self._row_of_node[:] = -1  # no rows are held between episodes but these
            self._cached = 0
            self._fields = self._fields[: self._max_rows].copy()
        self._goals = np.asarray(goals, dtype=np.float64).copy()
        self._goal_rows, self._sources = self._goal_fields(self._goals)

    def _set(self, rows: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._goals is None:
            raise RuntimeError("call set_goals() before asking for distances")
        goals, goal_rows, sources = self._goals, self._goal_rows, self._sources
        if rows is not None:
            goals, goal_rows, sources = goals[rows], goal_rows[rows], sources[rows]
        return goals, goal_rows, sources

    def __call__(self, positions: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """(B, N, 2) robot positions -> (B, N, M) distances to the goals of `set_goals`
        (`rows`: the envs of `positions` when they are a subset)."""
        goals, goal_rows, sources = self._set(rows)
        return self._lengths(np.asarray(positions, np.float64), goals, goal_rows, sources)

    def to(self, positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """(T, N, 2) positions, (T, M, 2) any goals -> (T, N, M) distances (the fields of new
        goal cells are computed and cached; the goals of `set_goals` stay)."""
        positions, goals = np.asarray(positions, np.float64), np.asarray(goals, np.float64)
        return self._lengths(positions, goals, *self._goal_fields(goals))

    def path(
        self, positions: np.ndarray, goals: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(B, N, 2) positions -> (B, N, M) path lengths and (B, N, M, 2) ways (`descent`) to
        the goals of `set_goals`, or to `goals` (B, M, 2), their fields looked up once."""
        positions, looked_up = np.asarray(positions, np.float64), self._look_up(goals)
        return self._lengths(positions, *looked_up), self._way(positions, *looked_up)

    def _look_up(self, goals: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(goals, goal rows, sources) of the goals of `set_goals` (None) or of any `goals`."""
        if goals is None:
            return self._set(None)
        goals = np.asarray(goals, np.float64)
        return (goals, *self._goal_fields(goals))

    def _lengths(
        self, positions: np.ndarray, goals: np.ndarray, goal_rows: np.ndarray, sources: np.ndarray
    ) -> np.ndarray:
        euclid = np.linalg.norm(positions[:, :, None, :] - goals[:, None, :, :], axis=-1)
        return euclid + self._detour(positions, euclid, goal_rows, sources)

    def descent(self, positions: np.ndarray, goals: np.ndarray | None = None) -> np.ndarray:
        """(B, N, 2) positions -> (B, N, M, 2) unit directions in which the distance to each
        goal falls fastest: the way along the shortest path. Exactly the straight direction
        to the goal where the detour is 0 (the straight line is free); behind an obstacle the
        detour's slope (central differences over half a cell) turns it round the obstacle.
        `goals`: (B, M, 2) other goals than those of `set_goals`."""
        return self._way(np.asarray(positions, np.float64), *self._look_up(goals))

    def _way(
        self, positions: np.ndarray, goals: np.ndarray, goal_rows: np.ndarray, sources: np.ndarray
    ) -> np.ndarray:
        """`descent` for goals whose fields are looked up."""
        delta = goals[:, None, :, :] - positions[:, :, None, :]  # (B, N, M, 2)
        euclid = np.linalg.norm(delta, axis=-1)
        straight = delta / np.maximum(euclid, 1e-12)[..., None]
        h = self.grid.resolution / 2
        slope = []
        for axis in (0, 1):
            shift = np.zeros(2)
            shift[axis] = h
            ahead, back = positions + shift, positions - shift
            parts = []
            for probe in (ahead, back):
                d = np.linalg.norm(probe[:, :, None, :] - goals[:, None, :, :], axis=-1)
                parts.append(self._detour(probe, d, goal_rows, sources))
            slope.append((parts[0] - parts[1]) / (2 * h))
        direction = straight - np.stack(slope, axis=-1)
        norm = np.linalg.norm(direction, axis=-1, keepdims=True)
        # on a ridge (two ways round of equal length) the slopes cancel the straight line
        return np.where(norm > 1e-9, direction / np.maximum(norm, 1e-12), straight)

    def _detour(
        self, positions: np.ndarray, euclid: np.ndarray, goal_rows: np.ndarray, sources: np.ndarray
    ) -> np.ndarray:
        """(B, N, M) the detour part of d (the module docstring) at `positions` (B, N, 2)."""
        grid = self.grid
        height, width = grid.free.shape
        scaled = (positions - grid.origin) / grid.resolution
        scaled = np.clip(scaled, 0.0, np.array([width - 1, height - 1], dtype=np.float64))
        low = np.minimum(np.floor(scaled).astype(np.int64), [width - 2, height - 2])
        low = np.maximum(low, 0)
        frac = scaled - low  # (B, N, 2) in [0, 1]
        detour = 0.0
        for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
            ix, iy = low[..., 0] + dx, low[..., 1] + dy  # (B, N)
            cell = iy * width + ix
            along = self._fields[goal_rows[:, None, :], cell[..., None]]  # (B, N, M)
            # the grid path and the straight line between the same two cell centres
            straight = np.linalg.norm(
                self._centres[cell][:, :, None, :] - sources[:, None, :, :], axis=-1
            )
            corner = np.maximum(0.0, along - OCTILE_BOUND * straight)
            weight = (frac[..., 0] if dx else 1 - frac[..., 0]) * (
                frac[..., 1] if dy else 1 - frac[..., 1]
            )
            detour = detour + weight[..., None] * corner
        return detour * np.minimum(1.0, euclid / NEAR_GOAL)

    @property
    def cached_fields(self) -> int:
        """Goal cells whose field is cached."""
        return self._cached
