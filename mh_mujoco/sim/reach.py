"""Is a task's episode long enough for its arena? The check behind the CLI's length warning.

A robot covers about `TRAVEL_FRACTION` x top speed x T x control_dt metres in a T-step episode.
A goal can appear anywhere in the free goal cells, and someone must walk there from the spawn
region: when the farthest goal cell lies farther (along free space) from the spawn region than
that, some episodes cannot succeed whatever the policy does at the heuristic's pace, and
`task_length_warning` says so, with the horizon that covers the longest spawn-to-goal path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from mh_mujoco.errors import display_path
from mh_mujoco.sim.arena import load_arena
from mh_mujoco.sim.arena_rules import SPAWN_CLEARANCE
from mh_mujoco.sim.arena_types import Arena
from mh_mujoco.sim.grid import free_graph, free_space_grid, geodesic_distance, region_mask
from mh_mujoco.sim.robots import robot_model

TRAVEL_FRACTION = 0.60
"""Mean speed of the scripted heuristic's point masses from spawn to their goal, as a fraction of
the top speed (acceleration, turns and the final approach included): 1.21 m/s of 2 m/s over 379
robots in tests/data/arenas/two_gates.xml, measured by
`MUJOCO_GL=egl python tools/experiments/measure_travel_rate.py tests/data/arenas/two_gates.xml --episodes 128`
(1.33 m/s in the open low.xml, so the gated figure is the cautious one). Used for every robot
kind: the diff-drive heuristic's pure-pursuit steering travels at 0.60 of its top speed there
too (`... measure_travel_rate.py tests/data/arenas/two_gates.xml --robot diff_drive`), and the
check is about the arena's length, not about one controller."""
SAMPLE_STRIDE = 4
"""Only for the message: the longest spawn-to-goal path is measured from every 4th spawn cell
in x and y (0.2 m apart), so the true farthest spawn cell may be up to 2 cells away in x and
y (0.14 m in the open) from the nearest one measured."""


@dataclass(frozen=True)
class TaskLength:
    """How far a task's robots must go and how far they get in one episode."""

    needed: float
    """m: free-space path from the spawn region to its farthest goal cell."""
    covered: float
    """m: what a robot covers in the episode at the measured pace."""
    longest: float
    """m: the longest path from a spawn cell to a goal cell (sampled; 0 unless too short)."""
    steps: int
    """T, real steps per episode."""
    steps_needed: int
    """Real steps that cover `longest` at the measured pace (0 unless too short)."""

    @property
    def too_short(self) -> bool:
        """Some goals are out of reach within the episode."""
        return self.needed > self.covered


def measure(arena: Arena, steps: int, control_dt: float, top_speed: float) -> TaskLength:
    """Compare the arena's spawn-to-goal paths with what a robot covers in `steps` steps.

    Args:
        arena: a loaded arena.
        steps: T, real steps per episode.
        control_dt: seconds per real step.
        top_speed: the robot's top speed (m/s) at the task's level-0 sensitivity.
    """
    grid = free_space_grid(arena, SPAWN_CLEARANCE)
    spawn = grid.free & region_mask(grid, arena.spawn_regions)
    goal = grid.free & region_mask(grid, arena.goal_regions)
    from_spawn = geodesic_distance(grid, spawn)[goal]
    needed = float(from_spawn[np.isfinite(from_spawn)].max(initial=0.0))
    pace = TRAVEL_FRACTION * top_speed * control_dt  # m per real step
    length = TaskLength(needed, pace * steps, 0.0, steps, 0)
    if not length.too_short:
        return length
    longest = _longest_path(grid, spawn, goal)
    return TaskLength(needed, pace * steps, longest, steps, math.ceil(longest / pace))


def _longest_path(grid, spawn: np.ndarray, goal: np.ndarray) -> float:
    """m: the longest shortest path from a (sampled) spawn cell to a goal cell."""
    index, graph = free_graph(grid)
    lattice = np.zeros_like(spawn)
    lattice[::SAMPLE_STRIDE, ::SAMPLE_STRIDE] = True
    sources = index[spawn & lattice] if (spawn & lattice).any() else index[spawn]
    distances = dijkstra(graph, directed=False, indices=sources)[:, index[goal]]
    return float(distances[np.isfinite(distances)].max(initial=0.0))


def task_length_warning(task) -> str | None:
    """One line saying that `task`'s episode is too short for its arena, or None.

    Args:
        task: a TaskSpec (anything with its `name`, `arena_path()`, `robot`, `levels`,
            `episode_steps` and `control_dt`).

    Raises:
        ArenaError: the task's arena breaks a rule.
    """
    top_speed = robot_model(task.robot).top_speed(task.levels[0].sensitivity)
    arena_path = task.arena_path()
    length = measure(load_arena(arena_path), task.episode_steps, task.control_dt, top_speed)
    if not length.too_short:
        return None
    return (
        f"task '{task.name}' is too short for its arena {display_path(arena_path)}: goals lie "
        f"up to {length.needed:.1f} m (free-space path) from the spawn region and spawn-to-goal "
        f"paths reach {length.longest:.1f} m, but a robot covers about {length.covered:.1f} m "
        f"in its {length.steps}-step episode ({TRAVEL_FRACTION * top_speed:.2f} m/s, the "
        f"heuristic's measured pace); make the episode (the product of the level horizons) at "
        f"least {length.steps_needed} steps"
    )
