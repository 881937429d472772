"""`spread_high` with range sensing (8 rays of 1 m at both levels) and sliding abstract moves (docs/MODEL.md, "Range sensing" and "Sliding abstract moves").

The same arena, robots, goals, hierarchy and success test as `spread_high`.

`python tasks/spread_high_sensing.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RangeSensing, spread_task

TASK = spread_task(
    name="spread_high_sensing",
    arena="high",
    robot="point_mass",
    sensing=RangeSensing(num_rays=8, max_range=1.0, levels=(0, 1)),
    abstract_moves="slide",
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
