"""Our own arena: 3 point-mass robots fetch 3 goals between warehouse shelf rows (aisles), K=2.

Run headless as a script to train it with its defaults: `python tasks/warehouse.py`
(the same as `mh-mujoco train warehouse --algo mhddpg`; pass --algo / --episodes to change them).
"""

from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="warehouse",
    arena="warehouse",
    robot="point_mass",
    num_robots=3,
    num_goals=3,
    levels=(LevelSpec(sensitivity=5.0, horizon=8), LevelSpec(sensitivity=30.0, horizon=5)),
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
