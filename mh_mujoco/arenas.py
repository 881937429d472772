"""Arenas beyond a task's own: run a task in another arena, and generate playable arenas.

- `with_arena(task, arena)`: the task with only its arena replaced (`eval`, `rollout`, `demo
  --arena`), the arena checked first (its first broken rule is the error, as `check-arena`
  words it).
- `generate_arena(seed, style, ...)`: a layout of `sim.generate`, kept only when it passes
  every arena rule, its farthest goal is within a 40-step episode's reach (`sim.reach`) and the
  scripted heuristic solves at least `MIN_HEURISTIC_SUCCESS` of `CHECK_EPISODES` episodes of
  the spread task on it (3 robots, 3 goals, the paper hierarchy); otherwise the next draw, up
  to `tries` draws. Draw d of seed S uses `numpy.random.default_rng([S, d])`, so a seed always
  gives the same file and no two seeds share a draw.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mh_mujoco.errors import UserError
from mh_mujoco.sim.arena import check_arena, load_arena
from mh_mujoco.sim.generate import STYLES, draw_layout, layout_xml
from mh_mujoco.task import ARENAS_DIR, TaskSpec, spread_task

MIN_HEURISTIC_SUCCESS = 0.95
"""A generated arena is kept when the heuristic succeeds in at least this share of episodes."""
CHECK_EPISODES = 200
"""Heuristic episodes of the check."""
CHECK_SEED = 70_000
"""Reset seed of the check's first round: neither `evaluate.EVAL_SEED` (100,000) nor the validation
seeds of evaluations during training (50,000 on), so an arena is never chosen on the episodes
its evaluations report."""
DEFAULT_TRIES = 10


def shipped_arenas() -> list[str]:
    """The arena names of assets/arenas/."""
    return sorted(path.stem for path in ARENAS_DIR.glob("*.xml"))


def with_arena(task: TaskSpec, arena: str) -> TaskSpec:
    """`task` with only its arena replaced, after checking the arena.

    Args:
        arena: a name in assets/arenas/ (without .xml) or a path to an .xml file.

    Raises:
        UserError: an unknown name, or an arena file that breaks a rule (`ArenaError`: the file
            and its first violation, as `check-arena` prints it).
    """
    text = str(arena)
    if not text.endswith(".xml") and text not in shipped_arenas():
        raise UserError(
            f"unknown arena {text!r}; give a shipped arena ({', '.join(shipped_arenas())}) "
            "or the path of an arena .xml file"
        )
    replaced = dataclasses.replace(task, arena=text)
    load_arena(replaced.arena_path())  # raises ArenaError (a UserError) naming the first rule
    return replaced


@dataclass(frozen=True, kw_only=True)
class Playability:
    """What the playability check measured on an arena."""

    ok: bool
    reason: str
    """Why it was refused ("" when ok)."""
    heuristic_success: float | None = None
    """Share of the check's episodes the heuristic solved (None: not run)."""
    episodes: int = 0
    farthest_goal_m: float = 0.0
    """Free-space path from the spawn region to its farthest goal cell."""
    reach_m: float = 0.0
    """What a robot covers in the 40-step episode at the heuristic's pace."""


def check_playable(
    path: str | Path, episodes: int | None = None, seed: int = CHECK_SEED
) -> Playability:
    """Does the spread task (3 robots, 3 goals, 40 steps) play in the arena file at `path`?

    In order: every arena rule, the episode-length check of `sim.reach` (the farthest goal
    within reach of a 40-step episode) and the scripted heuristic on `episodes` episodes
    (rounds of up to 64 reset with seeds seed, seed + 1, ...) against MIN_HEURISTIC_SUCCESS.
    """
    from mh_mujoco.evaluate import run_episodes
    from mh_mujoco.policies import scripted_env_policy
    from mh_mujoco.sim.reach import measure
    from mh_mujoco.sim.robots import robot_model

    episodes = CHECK_EPISODES if episodes is None else episodes
    issues = check_arena(path)
    if issues:
        return Playability(ok=False, reason=f"it breaks a rule: {issues[0]}")
    task = spread_task(name="generated", arena=str(Path(path).resolve()))
    top_speed = robot_model(task.robot).top_speed(task.levels[0].sensitivity)
    length = measure(load_arena(path), task.episode_steps, task.control_dt, top_speed)
    if length.too_short:
        reason = (
            f"goals lie up to {length.needed:.1f} m (free-space path) from the spawn region, "
            f"beyond the {length.covered:.1f} m a robot covers in {task.episode_steps} steps"
        )
        return Playability(
            ok=False, reason=reason, farthest_goal_m=length.needed, reach_m=length.covered
        )
    env, policy = scripted_env_policy(task, "heuristic", min(64, episodes), seed)
    success = float(run_episodes(env, policy, episodes, seed)["success"].mean())
    ok = success >= MIN_HEURISTIC_SUCCESS
    reason = "" if ok else (
        f"the scripted heuristic solves {100 * success:.1f} % of {episodes} episodes, below "
        f"{100 * MIN_HEURISTIC_SUCCESS:.0f} %"
    )  # fmt: skip
    return Playability(
        ok=ok,
        reason=reason,
        heuristic_success=success,
        episodes=episodes,
        farthest_goal_m=length.needed,
        reach_m=length.covered,
    )


@dataclass(frozen=True, kw_only=True)
class GeneratedArena:
    """A generated arena that passed the playability check."""

    xml: str
    """The arena file's text."""
    seed: int
    style: str
    meshes: bool
    draw: int
    """Which draw of the seed passed (0: the first)."""
    check: Playability


def arena_name(style: str, seed: int) -> str:
    """The model name and file stem of a generated arena: `<style>_<seed>`."""
    return f"{style}_{seed}"


def generate_arena(
    seed: int,
    style: str = "mixed",
    meshes: bool = False,
    tries: int = DEFAULT_TRIES,
    episodes: int | None = None,
) -> GeneratedArena:
    """The first of draws 0..tries-1 of `seed` that passes `check_playable` (on `episodes`
    heuristic episodes, default CHECK_EPISODES).

    Raises:
        UserError: an unknown style, or no draw passed (the message gives the last reason).
    """
    if style not in STYLES:
        raise UserError(f"unknown arena style {style!r}; valid: {', '.join(STYLES)}")
    if not (isinstance(tries, int) and tries >= 1):
        raise UserError(f"--tries must be an integer >= 1, got {tries!r}")
    name = arena_name(style, seed)
    episodes = CHECK_EPISODES if episodes is None else episodes
    reason = ""
    with tempfile.TemporaryDirectory(prefix="mh_mujoco_arena_") as folder:
        for draw in range(tries):
            layout = draw_layout(np.random.default_rng([seed, draw]), style, meshes)
            comment = (  # an XML comment holds no "--": the options are named, not flagged
                f" {name}: generated by mh-mujoco make-arena (seed {seed}, style {style}, "
                f"meshes {'on' if meshes else 'off'}, draw {draw}); rules: docs/ARENAS.md "
            )
            xml = layout_xml(layout, name, comment)
            path = Path(folder) / f"{name}.xml"
            path.write_text(xml)
            check = check_playable(path, episodes)
            if check.ok:
                return GeneratedArena(
                    xml=xml, seed=seed, style=style, meshes=meshes, draw=draw, check=check
                )
            reason = check.reason
    raise UserError(
        f"no playable {style} arena in {tries} draws of seed {seed} (the last: {reason}); "
        "try another --seed or more --tries"
    )
