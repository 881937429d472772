"""The warehouse family: the paper's spread task in our own arena, between shelf rows.

3 point-mass robots cover 3 goals in the aisles between warehouse shelf rows, with the paper's
hierarchy (K = 2, mu 5, 30; H 8 x 5 = 40 steps). Each row of VARIANTS is one task,
`warehouse[_<suffix>]`; its options are the TaskSpec fields it sets beyond the paper's task.

    python tasks/warehouse.py                             # list the tasks
    python tasks/warehouse.py warehouse_sensing [flags]   # train one headless

A task trains with `mh-mujoco train`'s flags (MH-DDPG unless --algo says otherwise). Elsewhere a
task is named alone (`mh-mujoco train warehouse ...`) or, by this file's path, as
`tasks/warehouse.py:warehouse`; the path alone is an error that lists the tasks.
"""

from mh_mujoco.task import RangeSensing, RewardSpec, TaskFamily, Variant

ARENAS = {"warehouse": "shelf rows split by a cross aisle; crates block some aisle ends"}

NEAREST_PATH = {
    "reward": RewardSpec(
        goal_term="matched", credit="per_robot", target_bonus=1.0, subgoal_distance="geodesic"
    ),
    "goal_order": "nearest",
    "sensing": RangeSensing(num_rays=8, max_range=1.0, levels=(0,)),
    "subgoal_view": "path",
}
"""The options of tasks/spread.py's `_nearest_path` (tests/test_suite.py holds them equal)."""

VARIANTS = (
    Variant(
        suffix="",
        arenas=("warehouse",),
        description="Our own arena: 3 point-mass robots cover 3 goals between shelf rows, K=2.",
    ),
    Variant(
        suffix="sensing",
        arenas=("warehouse",),
        options={
            "sensing": RangeSensing(num_rays=8, max_range=1.0, levels=(0, 1)),
            "abstract_moves": "slide",
        },
        description="""Range sensing (8 rays of 1 m at both levels) and sliding abstract moves.
The robots also read how far the shelves and walls are along 8 rays, and abstract robots slide
along the shelves instead of passing through them, so every subgoal is a place a robot fits
(docs/MODEL.md, "Range sensing" and "Sliding abstract moves").""",
    ),
    Variant(
        suffix="nearest_path",
        arenas=("warehouse",),
        options=NEAREST_PATH,
        description="""spread_high_nearest_path's task in the warehouse: goals nearest-first, rays, path view.
The options of tasks/spread.py's _nearest_path: no robot is told its goal (each sees the goals
nearest-first, with a bonus at its own), 8 rays of 1 m on the real robots, and the path view of
subgoals with geodesic subgoal distance (docs/MODEL.md, "Options"). The suite's nearest-first
task of the warehouse (`mh-mujoco suite`).""",
    ),
)

FAMILY = TaskFamily(prefix="", arenas=ARENAS, variants=VARIANTS)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(FAMILY)
