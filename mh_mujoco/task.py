"""Tasks as data: frozen, keyword-only dataclasses and the registry of `tasks/`.

Each parameter is defined once here, with its default and a one-line docstring. A file in
`tasks/` defines either one family, `FAMILY = TaskFamily(...)`: its variants and arenas as a
table, each (variant, arena) one named task (tasks/spread.py), or one task, `TASK =
TaskSpec(...)`, named by the file's stem (a user's own task file). The registry loads these
files by path (tasks/ is no Python package): `task_names()`, `registered_tasks()`,
`load_task(name | FILE.py | FILE.py:NAME | TaskSpec)`.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.fields import check_field_types

PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parent
ASSETS_DIR = REPO_ROOT / "assets"
ARENAS_DIR = ASSETS_DIR / "arenas"
TASKS_DIR = REPO_ROOT / "tasks"

ROBOT_KINDS = ("point_mass", "diff_drive")


class TaskError(UserError):
    """A task name, file or spec that is not valid; the message says what is valid."""


@dataclass(frozen=True, kw_only=True)
class LevelSpec:
    """One level of the hierarchy: 0 is the real MuJoCo level, K-1 the top."""

    sensitivity: float
    """mu_k: the level's action scale. Level 0's is the force gain; level k>0 moves
    (mu_k / mu_0) * v0 * dt per step at full command."""
    horizon: int
    """H_k: steps this level takes per step of the level above (per episode for the top)."""

    def __post_init__(self) -> None:
        check_field_types(self, TaskError)
        if not (math.isfinite(self.sensitivity) and self.sensitivity > 0):
            raise TaskError(
                f"level sensitivity must be a finite number > 0, got {self.sensitivity}"
            )
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise TaskError(f"level horizon must be an integer >= 1, got {self.horizon!r}")


PAPER_LEVELS = (LevelSpec(sensitivity=5.0, horizon=8), LevelSpec(sensitivity=30.0, horizon=5))
"""The paper's hierarchy (Table I): mu_0 = 5, mu_1 = 30; H_1 = 5 abstract steps of H_0 = 8 real
steps give the paper's 40-step episode."""


ABSTRACT_MOVES = ("free", "slide")
GOAL_TERMS = ("coverage", "assigned", "matched")
CREDITS = ("shared", "per_robot")
GOAL_ORDERS = ("fixed", "matched", "nearest")
GOAL_DISTANCES = ("euclidean", "geodesic")
GOAL_VIEWS = ("straight", "path")
MAX_MATCHED_ROBOTS = 8
"""The matched options enumerate all N! assignments of robots to goals: 40,320 at N = 8."""


@dataclass(frozen=True, kw_only=True)
class RewardSpec:
    """Reward terms (paper eqs. 21-25)."""

    robot_collision: float = -1.0
    """Added to a robot's level-0 reward for each other robot it touches in a step: in any of
    the step's physics substeps, so a graze that is over by the step's end counts."""
    obstacle_hit: float = -10.0
    """Added to a robot's level-0 reward in a step where it touches an obstacle in any of the
    step's physics substeps (once per step, however many substeps or obstacles)."""
    goal_weight: float = 1.0
    """Scale of the distance term (coverage at the top level, subgoal distance below)."""
    goal_term: str = "coverage"
    """The task's goal term: "coverage", -sum_j min_i d(robot_i, goal_j) (the paper's task:
    the robots choose who covers which goal), or "assigned", -sum_i d(robot_i, goal_i) (robot i
    owns goal i; needs N == M). "assigned" is a diagnostic variant: it removes the
    coordination problem and leaves the navigation. "matched": -sum_i d(robot_i, m(i)) under
    the assignment m of robots to goals with the least total distance at the start of
    each step (the one a "matched" goal_order shows the robots; needs N == M <=
    MAX_MATCHED_ROBOTS): the same task as "coverage" (return and success are scored as
    coverage), a learning signal that pulls each robot to a goal of its own."""
    credit: str = "shared"
    """Who gets which goal term: "shared" (the paper: every robot of a level gets the level's
    sum) or "per_robot": robot i gets its own part, -d(robot_i, subgoal_i) below the top and,
    at the top level, -d(robot_i, own goal) with goal_term "assigned" or "matched" (the
    coverage term has no owner per goal and stays shared)."""
    target_bonus: float = 0.0
    """Added to a robot's reward at every level in a step that ends with it within the task's
    success radius of its own target (its subgoal below the top; at the top its assigned or
    matched goal, or with "coverage" its nearest goal). 0: the paper's reward."""
    subgoal_bonus: float | None = None
    """The target bonus at the levels below the top (a robot within the success radius of its
    subgoal), so level 0's pull into the last centimetres can change without the top
    level's; None: `target_bonus` at every level."""
    subgoal_team_share: float = 0.0
    """With per-robot credit, the share of each robot's goal reward at the levels below the
    top (its subgoal term and target bonus; contacts stay its own) that is replaced by the
    mean over the level's robots: robot i learns from (1 - s) r_i + s mean_j r_j. A robot on
    its subgoal then gains when it makes way for one still on its way. 0 (the default): the
    robot's own reward; 1: the mean (the shared credit's, scaled by 1/N). In [0, 1]."""
    goal_distance: str = "euclidean"
    """How the top level's goal term (and the "matched" assignment, for the reward and the
    goal order) measures robot-goal distances: "euclidean" (the paper: straight lines) or
    "geodesic": the straight line plus the detour the obstacles force, a path length through
    the arena's free space (`sim.geodesic`; the same as "euclidean" wherever the straight line
    is free). Subgoal terms (see `subgoal_distance`), the target bonus, the reported return
    and the success test stay Euclidean."""
    subgoal_distance: str = "euclidean"
    """How the levels below the top measure a robot's distance to its subgoal in their goal
    term: "euclidean" (the paper) or "geodesic", the same path length as `goal_distance`'s
    (the way round obstacles a subgoal behind one needs). The target bonus stays Euclidean."""


@dataclass(frozen=True, kw_only=True)
class RangeSensing:
    """Range sensing: R rays per robot in the plane, each reading the distance to the first
    obstacle or wall it meets, divided by `max_range` and capped at 1 (docs/MODEL.md)."""

    num_rays: int = 0
    """R, rays per robot, evenly spaced over 360 degrees starting at the robot's heading (a
    point mass does not turn: its heading is +x). 0: no rays (the paper's observation)."""
    max_range: float = 1.0
    """Metres at which a ray reads 1 (nothing nearer)."""
    see_robots: bool = False
    """Level-0 rays also stop at other robots. Abstract levels' rays see obstacles and walls
    only (their robots are not in the simulation)."""
    levels: tuple[int, ...] = (0,)
    """The levels whose observation ends with the R ray readings: 0 is the real level; an
    abstract level's rays start from its abstract robots."""

    def __post_init__(self) -> None:
        check_field_types(self, TaskError)
        if not (isinstance(self.num_rays, int) and self.num_rays >= 0):
            raise TaskError(f"sensing num_rays must be an integer >= 0, got {self.num_rays!r}")
        if not (math.isfinite(self.max_range) and self.max_range > 0):
            raise TaskError(f"sensing max_range must be a finite number > 0, got {self.max_range}")
        if not all(isinstance(k, int) and k >= 0 for k in self.levels):
            raise TaskError(f"sensing levels must be level indices >= 0, got {self.levels!r}")

    @property
    def enabled(self) -> bool:
        return self.num_rays > 0 and len(self.levels) > 0


@dataclass(frozen=True, kw_only=True)
class TaskSpec:
    """Everything that defines a benchmark task: one row of a family's table in `tasks/`."""

    name: str
    """Task name, unique among the tasks of `tasks/`."""
    arena: str
    """Arena file: a name in `assets/arenas/` (without .xml) or a path to an MJCF file."""
    robot: str = "point_mass"
    """Robot kind: one of ROBOT_KINDS."""
    num_robots: int = 3
    """N, robots in each environment."""
    num_goals: int = 3
    """M, goals in each environment."""
    levels: tuple[LevelSpec, ...] = PAPER_LEVELS
    """The hierarchy, level 0 (real) first. The episode is prod(horizon) real steps."""
    reward: RewardSpec = field(default_factory=RewardSpec)
    """Reward terms."""
    success_radius: float = 0.1
    """A goal is covered when a robot's centre is within this distance (m)."""
    control_dt: float = 0.1
    """Seconds of simulated time per real step."""
    physics_substeps: int = 5
    """MuJoCo steps per real step (timestep = control_dt / substeps)."""
    anchor: bool = False
    """False: paper mode, abstract robots evolve on their own. True: re-sync each abstract
    level to the level below at every one of its steps (HAC-style)."""
    min_goal_separation: float = 0.3
    """Goals of one episode are at least this far apart (m)."""
    goal_order: str = "fixed"
    """Order of the goals in the top level's observation (and the flat task's): "fixed" (the
    paper: the goals' own order, the same for every robot) or "matched": robot i sees first
    the goal the least-total-distance assignment gives it, then those of robots i+1, ...,
    i-1 (needs N == M <= MAX_MATCHED_ROBOTS). "matched" hands the robots the assignment
    (the env solves the coordination); results that use it name it. "nearest": robot i sees
    the goals sorted by its own distance to them, nearest first (an egocentric order, as
    permutation-invariant inputs use: no assignment, each robot's order is its own;
    distances as the top level's goal term measures them, `RewardSpec.goal_distance`)."""
    sensing: RangeSensing = field(default_factory=RangeSensing)
    """Range sensing of obstacles and walls (off by default: the paper's observation)."""
    abstract_moves: str = "free"
    """How abstract robots move: "free" (the paper: through obstacles, clipped to the bounds)
    or "slide": a move that would enter the clearance zone of an obstacle or a wall (the robot
    radius around it, on the arena's free-space grid) slides along it or stops there, so every
    abstract position, and so every subgoal, is a place a real robot fits."""
    goal_view: str = "straight"
    """How the top level (and the flat task's only level) observes each goal: "straight" (the
    paper: the straight line's distance and angle) or "path": the length of the shortest path
    through the arena's free space and the bearing of the way along it, the direction in
    which that length falls fastest (`sim.geodesic`; the same pair as "straight" wherever the
    straight line is free). The env then plans the way round obstacles, as a robot with a map
    and a path planner would; results that use it name it."""
    subgoal_view: str = "straight"
    """How the levels below the top observe their subgoals (their own first, then the other
    robots'): "straight" (the paper) or "path", as `goal_view`. With the paper's free abstract
    moves a subgoal may lie behind an obstacle; "path" shows the robot the way round to it."""
    heading_view: bool = False
    """True: each real robot also observes the cosine and sine of its heading, the last two
    values of level 0's observation (after any range readings; the flat task's only level
    likewise). A differential-drive robot's rays turn with it and its wheels drive along its
    heading, neither of which the paper's observation shows; a point mass does not turn (its
    heading reads (1, 0)). False (the paper): no heading."""
    training_arenas: tuple[str, ...] = ()
    """Arenas (names or MJCF paths, as `arena`) that training draws from, one per round of B
    envs: round r of a run of seed s plays `training_arenas[i]`, i drawn from (s, r) alone, so
    a resume draws as a straight run does. Empty (the paper): `arena` alone. Evaluation,
    rollouts and demos play `arena` (or `--arena`); the arenas must share the robots' playable
    bounds only as far as the task's goals and spawns need (check-arena's rules)."""
    arena_curriculum_rounds: int = 0
    """A curriculum over `training_arenas`, listed easiest first: over the first C rounds the
    arenas open one by one in their order, round r drawing among the first
    min(n, 1 + floor(r n / C)) of the n (the first arena alone until round C / n, ...), all n
    from round C on. Still a function of (seed, round) alone. 0 (the default): every arena
    from the first round. Needs `training_arenas`."""

    def __post_init__(self) -> None:
        check_field_types(self, TaskError)
        check_field_types(self.reward, TaskError)  # its choices and ranges: below
        if not all(isinstance(a, str) and a for a in self.training_arenas):
            raise TaskError(
                f"training_arenas must be arena names or .xml paths, got {self.training_arenas!r}"
            )
        if self.arena_curriculum_rounds < 0 or (
            self.arena_curriculum_rounds and not self.training_arenas
        ):
            raise TaskError(
                "arena_curriculum_rounds must be >= 0, and > 0 only with training_arenas, got "
                f"{self.arena_curriculum_rounds!r}"
            )
        if not self.reward.goal_weight > 0:
            raise TaskError(f"reward goal_weight must be > 0, got {self.reward.goal_weight!r}")
        if self.robot not in ROBOT_KINDS:
            raise TaskError(f"unknown robot kind {self.robot!r}; valid: {', '.join(ROBOT_KINDS)}")
        for what, value in (("num_robots", self.num_robots), ("num_goals", self.num_goals)):
            if not (isinstance(value, int) and value >= 1):
                raise TaskError(f"{what} must be an integer >= 1, got {value!r}")
        if len(self.levels) < 1:
            raise TaskError("a task needs at least one level (levels=(LevelSpec(...), ...))")
        for k in range(1, len(self.levels)):
            if self.levels[k].sensitivity < self.levels[k - 1].sensitivity:
                raise TaskError(
                    f"level {k} sensitivity {self.levels[k].sensitivity} is below level {k - 1}'s "
                    f"{self.levels[k - 1].sensitivity}; sensitivities must not decrease upwards"
                )
        if self.reward.goal_term not in GOAL_TERMS:
            raise TaskError(
                f"unknown reward goal_term {self.reward.goal_term!r}; valid: {', '.join(GOAL_TERMS)}"
            )
        if self.reward.credit not in CREDITS:
            raise TaskError(
                f"unknown reward credit {self.reward.credit!r}; valid: {', '.join(CREDITS)}"
            )
        for what in ("goal_distance", "subgoal_distance"):
            if getattr(self.reward, what) not in GOAL_DISTANCES:
                raise TaskError(
                    f"unknown reward {what} {getattr(self.reward, what)!r}; valid: "
                    f"{', '.join(GOAL_DISTANCES)}"
                )
        if self.abstract_moves not in ABSTRACT_MOVES:
            raise TaskError(
                f"unknown abstract_moves {self.abstract_moves!r}; valid: {', '.join(ABSTRACT_MOVES)}"
            )
        beyond = [k for k in self.sensing.levels if k >= len(self.levels)]
        if self.sensing.num_rays and beyond:
            raise TaskError(
                f"sensing levels {beyond} do not exist: the task has levels 0..{len(self.levels) - 1}"
            )
        if self.goal_order not in GOAL_ORDERS:
            raise TaskError(
                f"unknown goal_order {self.goal_order!r}; valid: {', '.join(GOAL_ORDERS)}"
            )
        for what in ("goal_view", "subgoal_view"):
            if getattr(self, what) not in GOAL_VIEWS:
                raise TaskError(
                    f"unknown {what} {getattr(self, what)!r}; valid: {', '.join(GOAL_VIEWS)}"
                )
        for what in ("target_bonus", "subgoal_bonus"):
            bonus = getattr(self.reward, what)
            if bonus is not None and not math.isfinite(bonus):
                raise TaskError(f"reward {what} must be finite, got {bonus}")
        share = self.reward.subgoal_team_share
        if not (math.isfinite(share) and 0.0 <= share <= 1.0):
            raise TaskError(f"reward subgoal_team_share must be in [0, 1], got {share}")
        if share and self.reward.credit != "per_robot":
            raise TaskError(
                "reward subgoal_team_share needs credit 'per_robot' (shared credit already "
                f"gives every robot the level's sum), got credit {self.reward.credit!r}"
            )
        paired = [
            what
            for what, used in (
                ("goal_term 'assigned'", self.reward.goal_term == "assigned"),
                ("goal_term 'matched'", self.reward.goal_term == "matched"),
                ("goal_order 'matched'", self.goal_order == "matched"),
            )
            if used
        ]
        if paired and self.num_robots != self.num_goals:
            raise TaskError(
                f"{paired[0]} needs num_robots == num_goals, got {self.num_robots} "
                f"and {self.num_goals}"
            )
        matched = self.reward.goal_term == "matched" or self.goal_order == "matched"
        if matched and self.num_robots > MAX_MATCHED_ROBOTS:
            raise TaskError(
                f"the matched options need num_robots <= {MAX_MATCHED_ROBOTS}, "
                f"got {self.num_robots}"
            )
        if not (self.success_radius > 0 and math.isfinite(self.success_radius)):
            raise TaskError(f"success_radius must be > 0, got {self.success_radius}")
        if not (self.control_dt > 0 and math.isfinite(self.control_dt)):
            raise TaskError(f"control_dt must be > 0, got {self.control_dt}")
        if not (isinstance(self.physics_substeps, int) and self.physics_substeps >= 1):
            raise TaskError(
                f"physics_substeps must be an integer >= 1, got {self.physics_substeps!r}"
            )

    def tail_columns(self, level: int) -> int:
        """Values of level k's observation after its (distance, angle) pairs: R range readings
        where level k senses range, then the heading's cosine and sine at level 0 with
        `heading_view`. Learners leave them out of the pairs' Cartesian features."""
        rays = self.sensing.num_rays if self.sensing.enabled and level in self.sensing.levels else 0
        return rays + (2 if self.heading_view and level == 0 else 0)

    @property
    def num_levels(self) -> int:
        """K."""
        return len(self.levels)

    @property
    def episode_steps(self) -> int:
        """T, real steps per episode: the product of the horizons."""
        return math.prod(level.horizon for level in self.levels)

    def flat(self) -> TaskSpec:
        """The same task with one level (for DDPG and MADDPG): the real level runs the whole
        episode (T steps) against the task goals."""
        base = self.levels[0]
        sensing = dataclasses.replace(
            self.sensing, levels=tuple(k for k in self.sensing.levels if k == 0)
        )
        return dataclasses.replace(
            self,
            levels=(LevelSpec(sensitivity=base.sensitivity, horizon=self.episode_steps),),
            sensing=sensing,
        )

    def arena_path(self) -> Path:
        """The arena file this task uses."""
        path = Path(self.arena)
        if path.suffix == ".xml":
            return path if path.is_absolute() else (Path.cwd() / path)
        return ARENAS_DIR / f"{self.arena}.xml"

    def to_dict(self) -> dict:
        """A JSON-ready dict of every field."""
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(data: dict) -> TaskSpec:
        """Inverse of to_dict."""
        data = dict(data)
        data["levels"] = tuple(LevelSpec(**level) for level in data["levels"])
        data["reward"] = RewardSpec(**data["reward"])
        if "training_arenas" in data:  # JSON lists; absent from run dirs made before it
            data["training_arenas"] = tuple(data["training_arenas"])
        if "sensing" in data:  # absent from run dirs made before range sensing
            sensing = dict(data["sensing"])
            sensing["levels"] = tuple(sensing.get("levels", (0,)))
            data["sensing"] = RangeSensing(**sensing)
        return TaskSpec(**data)


def spread_task(*, name: str, arena: str, robot: str = "point_mass", **overrides) -> TaskSpec:
    """The paper's cooperative navigation task (3 robots cover 3 goals, K = 2) in an arena.

    Args:
        name: the task name.
        arena: arena name in assets/arenas/ or path to an MJCF file.
        robot: one of ROBOT_KINDS.
        **overrides: any other TaskSpec field.
    """
    fields = {"num_robots": 3, "num_goals": 3, "levels": PAPER_LEVELS, **overrides}
    return TaskSpec(name=name, arena=arena, robot=robot, **fields)


# -- task families: one file per family, its variants and arenas as a table --------------------
@dataclass(frozen=True, kw_only=True)
class Variant:
    """A row of a family's table: one variant of the family's base task, in some of its arenas."""

    suffix: str
    """The last part of the variant's task names ("" for the family's base task)."""
    arenas: tuple[str, ...]
    """The family's arenas it is registered in, one task each."""
    description: str
    """Why the variant exists: what it changes and what it shows. Its first line is a summary."""
    options: dict = field(default_factory=dict)
    """TaskSpec fields it sets (passed on to the family's `make`)."""


@dataclass(frozen=True, kw_only=True)
class TaskFamily:
    """The tasks of one family file (its `FAMILY = TaskFamily(...)`).

    Each variant gives one task per arena it lists, named `<prefix>_<arena>_<suffix>` with
    empty parts left out: `spread_mid_nearest_path`, or `warehouse_sensing` with no prefix.
    """

    prefix: str
    """The first part of the family's task names ("" for none)."""
    arenas: dict[str, str]
    """Arena (a name in assets/arenas/, and the middle part of the names) -> what it holds."""
    variants: tuple[Variant, ...]
    """The table, in the order `python tasks/FILE.py` lists it."""
    make: Callable[..., TaskSpec] = spread_task
    """Builds a task from its name, its arena and a variant's options."""

    def __post_init__(self) -> None:
        for variant in self.variants:
            unknown = [arena for arena in variant.arenas if arena not in self.arenas]
            if unknown:
                raise TaskError(
                    f"variant {variant.suffix!r} lists arenas {unknown} that the family lacks; "
                    f"its arenas: {', '.join(self.arenas)}"
                )

    def task_name(self, variant: Variant, arena: str) -> str:
        """The name of `variant`'s task in `arena`."""
        return "_".join(part for part in (self.prefix, arena, variant.suffix) if part)

    @functools.cached_property
    def tasks(self) -> dict[str, tuple[TaskSpec, str]]:
        """Task name -> (its TaskSpec, its variant's description), in table order."""
        tasks: dict[str, tuple[TaskSpec, str]] = {}
        for variant in self.variants:
            for arena in variant.arenas:
                name = self.task_name(variant, arena)
                if name in tasks:
                    raise TaskError(f"the family defines task {name!r} twice")
                tasks[name] = (
                    self.make(name=name, arena=arena, **variant.options),
                    variant.description,
                )
        return tasks

    def listing(self) -> str:
        """The table as text: the arenas, then each variant's tasks and summary line."""
        lines = ["arenas:", *(f"  {arena:<10} {about}" for arena, about in self.arenas.items())]
        lines.append("tasks:")
        for variant in self.variants:
            names = ", ".join(self.task_name(variant, arena) for arena in variant.arenas)
            lines += [f"  {names}", f"      {variant.description.splitlines()[0]}"]
        return "\n".join(lines)


# -- the registry: the tasks of every file in tasks/ -------------------------------------------
@dataclass(frozen=True, kw_only=True)
class RegisteredTask:
    """A task of `tasks/`: its spec, the file that defines it and why it exists."""

    task: TaskSpec
    file: Path
    description: str
    """The variant's description (a one-task file: its module docstring)."""


def _load_task_file(path: Path) -> tuple[TaskSpec | TaskFamily, str]:
    """A task file's `TASK` (one TaskSpec) or `FAMILY` (a TaskFamily), and its docstring."""
    spec = importlib.util.spec_from_file_location(f"mh_mujoco_task_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise TaskError(f"cannot import task file {path}")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except TaskError:
        raise
    except Exception as exc:  # a user's task file: report, do not crash
        raise TaskError(f"task file {path} failed to import: {type(exc).__name__}: {exc}") from exc
    task, family = getattr(module, "TASK", None), getattr(module, "FAMILY", None)
    if isinstance(task, TaskSpec) and family is None:
        return task, (module.__doc__ or "").strip()
    if isinstance(family, TaskFamily) and task is None:
        _ = family.tasks  # builds them all: a bad variant is an error of its file
        return family, (module.__doc__ or "").strip()
    raise TaskError(
        f"task file {path} must define TASK = TaskSpec(...) or FAMILY = TaskFamily(...)"
    )


def registered_tasks() -> dict[str, RegisteredTask]:
    """Every task of the files in `tasks/` by name, sorted: a family file's variants, and a
    one-task file's TASK under its file stem. Files whose stem starts with "_" are skipped."""
    found: dict[str, RegisteredTask] = {}
    for path in sorted(TASKS_DIR.glob("*.py")):
        if path.stem.startswith("_"):
            continue
        loaded, doc = _load_task_file(path)
        if isinstance(loaded, TaskSpec):
            tasks = {path.stem: (loaded, doc)}
        else:
            tasks = loaded.tasks
        for name, (task, description) in tasks.items():
            if name in found:
                raise TaskError(
                    f"task {name!r} is defined by both {found[name].file} and {path}; "
                    "task names must be unique in tasks/"
                )
            found[name] = RegisteredTask(task=task, file=path, description=description)
    return dict(sorted(found.items()))


def task_names() -> list[str]:
    """Names of the tasks in `tasks/`, sorted."""
    return list(registered_tasks())


def _split_file_variant(text: str) -> tuple[Path, str | None] | None:
    """`FILE.py` -> (FILE.py, None); `FILE.py:NAME` -> (FILE.py, NAME); anything else None."""
    if text.endswith(".py"):
        return Path(text), None
    head, colon, name = text.rpartition(":")
    if colon and head.endswith(".py") and name:
        return Path(head), name
    return None


def load_task(task: str | Path | TaskSpec) -> TaskSpec:
    """Resolve a TaskSpec, a task name (any task of `tasks/`), or a task file's path: a file
    with one `TASK`, or a family file with the name of one of its tasks (`FILE.py:NAME`)."""
    if isinstance(task, TaskSpec):
        return task
    text = str(task)
    file_variant = _split_file_variant(text)
    if file_variant is not None:
        path, name = file_variant
        if not path.is_file():
            raise TaskError(f"task file {path} does not exist")
        loaded, _ = _load_task_file(path)
        if isinstance(loaded, TaskSpec):
            if name is not None:
                raise TaskError(f"task file {path} defines one TASK; give it as {path} alone")
            return loaded
        names = ", ".join(loaded.tasks)
        if name is None:
            raise TaskError(
                f"task file {path} defines a family of tasks; name one as {path}:NAME "
                f"(or by its name alone if the file is in tasks/): {names}"
            )
        if name not in loaded.tasks:
            raise TaskError(f"task file {path} has no task {name!r}; its tasks: {names}")
        return loaded.tasks[name][0]
    tasks = registered_tasks()
    if text not in tasks:
        raise TaskError(
            f"unknown task {text!r}; known tasks: {', '.join(tasks)} (or a path to a task .py "
            "file, FILE.py:NAME for a task of a family file)"
        )
    return tasks[text].task
