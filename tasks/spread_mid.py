"""Paper setting, mid complexity: 3 point-mass robots, 3 goals, a few obstacles between start and goals, K=2 (mu 5, 30).

Run headless as a script to train it with its defaults: `python tasks/spread_mid.py`
(the same as `mh-mujoco train spread_mid --algo mhddpg`; pass --algo / --episodes to change them).
"""

from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="spread_mid",
    arena="mid",
    robot="point_mass",
    num_robots=3,
    num_goals=3,
    levels=(LevelSpec(sensitivity=5.0, horizon=8), LevelSpec(sensitivity=30.0, horizon=5)),
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
