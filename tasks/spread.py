"""The spread family: the paper's cooperative navigation task and the variants of docs/MODEL.md.

3 robots cover 3 goals with a hierarchy of K = 2 levels (mu 5, 30; H 8 x 5 = 40 steps), in three
arenas. Each row of VARIANTS is one variant, registered once per arena it lists as the task
`spread_<arena>[_<suffix>]`; its options are the TaskSpec fields it sets beyond the paper's task,
its description says why it exists. Return and success are always scored as the paper's
coverage task.

    python tasks/spread.py                                   # list the arenas and tasks
    python tasks/spread.py spread_mid_nearest_path [flags]   # train one headless

A task trains with `mh-mujoco train`'s flags (MH-DDPG unless --algo says otherwise). Elsewhere a
task is named alone (`mh-mujoco train spread_mid_nearest_path ...`) or, by this file's path,
as `tasks/spread.py:spread_mid_nearest_path`; the path alone is an error that lists the tasks.
"""

from mh_mujoco.task import RangeSensing, RewardSpec, TaskFamily, Variant

ARENAS = {
    "low": "no obstacles (the paper's low complexity)",
    "mid": "a few obstacles between start and goals (mid complexity)",
    "high": "obstacles forming detours and narrow passages (high complexity)",
}
ALL = ("low", "mid", "high")
SHIPPED_ARENAS = ("low", "mid", "high", "warehouse")
OBSTACLES = ("mid", "high")

MATCHED = {"reward": RewardSpec(goal_term="matched", credit="per_robot"), "goal_order": "matched"}
NEAREST = {
    "reward": RewardSpec(goal_term="matched", credit="per_robot", target_bonus=1.0),
    "goal_order": "nearest",
}
RAYS = {"sensing": RangeSensing(num_rays=8, max_range=1.0, levels=(0,))}
SLIDE = {"abstract_moves": "slide"}
SENSING = {"sensing": RangeSensing(num_rays=8, max_range=1.0, levels=(0, 1)), **SLIDE}
PATH = {
    "reward": RewardSpec(
        goal_term="matched", credit="per_robot", target_bonus=1.0, subgoal_distance="geodesic"
    ),
    "subgoal_view": "path",
}

VARIANTS = (
    Variant(
        suffix="",
        arenas=ALL,
        description="The paper's setting: 3 point-mass robots, 3 goals, K=2 (mu 5, 30).",
    ),
    Variant(
        suffix="diffdrive",
        arenas=ALL,
        options={"robot": "diff_drive"},
        description="Differential-drive robots (two wheels, two casters) instead of point masses.",
    ),
    Variant(
        suffix="matched",
        arenas=ALL,
        options=MATCHED,
        description="""The learning options of docs/MODEL.md that the `strong` runs use.
- the top-level goal term is "matched" with per-robot credit: robot i is rewarded by
  -d(robot_i, m(i)), m the least-total-distance assignment of robots to goals at the start of
  the step, and each lower-level robot by its own subgoal distance;
- goal_order "matched": robot i observes its matched goal first (the env solves the
  assignment; results name it).""",
    ),
    Variant(
        suffix="matched_reward",
        arenas=("low",),
        options={"reward": MATCHED["reward"]},
        description="""Ablation of _matched: the matched per-robot reward, but the paper's goal order.
Every robot observes the goals in their own fixed order, as in the paper: the robots must work
out the assignment themselves. Comparing the two shows what handing them the assignment is
worth.""",
    ),
    Variant(
        suffix="matched_rays",
        arenas=OBSTACLES,
        options={**MATCHED, **RAYS},
        description="""_matched with range sensing alone: 8 rays of 1 m on the real robots.
Abstract moves stay free (docs/MODEL.md, "Range sensing" and "Sliding abstract moves").""",
    ),
    Variant(
        suffix="matched_slide",
        arenas=OBSTACLES,
        options={**MATCHED, **SLIDE},
        description="""_matched with sliding abstract moves alone (no range sensing).
See docs/MODEL.md, "Range sensing" and "Sliding abstract moves".""",
    ),
    Variant(
        suffix="matched_sensing",
        arenas=OBSTACLES,
        options={**MATCHED, **SENSING},
        description="""_matched with range sensing (8 rays of 1 m at both levels) and sliding abstract moves.
See docs/MODEL.md, "Range sensing" and "Sliding abstract moves".""",
    ),
    Variant(
        suffix="sensing",
        arenas=OBSTACLES,
        options=SENSING,
        description="""Range sensing (8 rays of 1 m at both levels) and sliding abstract moves.
See docs/MODEL.md, "Range sensing" and "Sliding abstract moves".""",
    ),
    Variant(
        suffix="assigned",
        arenas=("low",),
        options={"reward": RewardSpec(goal_term="assigned")},
        description="""Diagnostic: robot i owns goal i (reward -sum_i d(robot_i, goal_i)).
Only the goal term of the reward changes, from the coverage form (the robots must agree on who
covers which goal) to a fixed assignment. Comparing the two separates the coordination problem
from navigation (docs/RESULTS.md).""",
    ),
    Variant(
        suffix="anchor",
        arenas=("mid",),
        options={"anchor": True},
        description="""Ablation: the paper's task in anchor mode (HAC-style).
Before every upper-level step the abstract robots are re-synced to the real robots' positions,
so the top level plans from where the real robots are instead of where its own kinematic robots
drifted to (the paper's mode). Only MH-DDPG (K=2) sees a difference.""",
    ),
    Variant(
        suffix="nearest",
        arenas=("low",),
        options=NEAREST,
        description="""Without the env's assignment: the goals nearest-first, with a bonus at the goal.
Changed (docs/MODEL.md, "Options"):
- the top-level goal term is "matched" with per-robot credit, as in _matched;
- goal_order "nearest": robot i observes the goals sorted by its own distance, nearest first.
  No robot is told its goal: who covers which is left to the learners;
- target_bonus 1.0: +1 for a robot in a step that ends with it within the success radius of
  its own target (its matched goal at the top, its subgoal below).""",
    ),
    Variant(
        suffix="nearest_rays",
        arenas=OBSTACLES,
        options={**NEAREST, **RAYS},
        description="""_nearest with range sensing: 8 rays of 1 m on the real robots.
The options of _nearest, and the rays of _matched_rays (docs/MODEL.md, "Range sensing").""",
    ),
    Variant(
        suffix="nearest_path",
        arenas=OBSTACLES,
        options={**NEAREST, **RAYS, **PATH},
        description="""_nearest_rays with the path view of subgoals: level 0 is shown the way round obstacles.
Added to the options of _nearest_rays:
- subgoal_view "path": each real robot observes its subgoal (and the other robots') as the
  length of the shortest path through the arena's free space and the bearing of the way along
  it, instead of the straight line's distance and angle (docs/MODEL.md, "Path views"). The
  top level keeps the paper's free, obstacle-blind moves and straight view, so subgoals may
  lie behind a barrier; the view shows level 0 the way there. The env does the path planning
  a robot with a map would do: results that use it name it;
- subgoal_distance "geodesic": level 0 is paid by that path length to its subgoal, so going
  round a barrier is not paid less than pressing on it.""",
    ),
    Variant(
        suffix="nearest_path_arenas",
        arenas=("high",),
        options={**NEAREST, **RAYS, **PATH, "training_arenas": SHIPPED_ARENAS},
        description="""_nearest_path trained across the shipped arenas, evaluated in high.
The options of _nearest_path; training draws one of low, mid, high and warehouse per round of
B envs (`TaskSpec.training_arenas`), so that one policy learns every layout; evaluation,
rollouts and demos play high unless `--arena` says otherwise.""",
    ),
)

FAMILY = TaskFamily(prefix="spread", arenas=ARENAS, variants=VARIANTS)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(FAMILY)
