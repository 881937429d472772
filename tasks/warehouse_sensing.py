"""`warehouse` with range sensing (8 rays of 1 m at both levels) and sliding abstract moves
(docs/MODEL.md, "Range sensing" and "Sliding abstract moves").

The same arena, robots, goals, hierarchy, reward and success test as `warehouse`; the robots
also read how far the shelves and walls are along 8 rays, and abstract robots slide along the
shelves instead of passing through them, so every subgoal is a place a robot fits.

`python tasks/warehouse_sensing.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RangeSensing, spread_task

TASK = spread_task(
    name="warehouse_sensing",
    arena="warehouse",
    robot="point_mass",
    sensing=RangeSensing(num_rays=8, max_range=1.0, levels=(0, 1)),
    abstract_moves="slide",
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
