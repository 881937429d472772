"""The arena's data types: a loaded `Arena`, the `ArenaIssue`s of its rules and their `Report`.

Pure data (numpy only), imported by the loader (`arena.py`), the rules (`arena_rules.py`), the
free-space grid (`grid.py`) and everything that takes a loaded arena; it imports none of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True, kw_only=True)
class Arena:
    """A validated arena: the geometry the scene, abstract levels and samplers need."""

    path: Path
    """The MJCF file."""
    name: str
    """File stem."""
    bounds: np.ndarray
    """(2, 2) float64 playable rectangle [[xmin, ymin], [xmax, ymax]]."""
    spawn_regions: np.ndarray
    """(R, 2, 2) float64 spawn rectangles; the bounds when the file has none."""
    goal_regions: np.ndarray
    """(Q, 2, 2) float64 goal rectangles; the bounds when the file has none."""
    obstacle_footprints: tuple[np.ndarray, ...]
    """XY convex polygons (P_i, 2), counter-clockwise, world frame, one per obstacle geom."""
    wall_footprints: tuple[np.ndarray, ...]
    """The same for the wall geoms."""
    obstacle_geom_names: tuple[str, ...]
    """Obstacle geom names, in the order of `obstacle_footprints`."""


@dataclass(frozen=True)
class ArenaIssue:
    """One violated arena rule."""

    rule: str
    """Rule name, as in docs/ARENAS.md (e.g. 'floor', 'mesh-convex')."""
    element: str
    """The offending element, e.g. "geom 'rock_1'" or the file name."""
    message: str
    """What is wrong and what is valid."""

    def __str__(self) -> str:
        return f"rule '{self.rule}': {self.element}: {self.message}"


@dataclass
class Report:
    """Issues collected while inspecting one file."""

    issues: list[ArenaIssue] = field(default_factory=list)

    def add(self, rule: str, element: str, message: str) -> None:
        self.issues.append(ArenaIssue(rule, element, message))


@dataclass(frozen=True)
class Labels:
    """How the issues name the arena's pieces (the geometry itself is in `Arena`)."""

    obstacles: tuple[str, ...]
    """One label per obstacle footprint, e.g. "geom 'rock_1'"."""
    walls: tuple[str, ...]
    """One label per wall footprint."""
    spawn: tuple[str, ...]
    """The `spawn_region*` site names, in the order of `Arena.spawn_regions`; () for none."""
    goal: tuple[str, ...]
    """The same for `goal_region*`."""
