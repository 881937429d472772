"""Diff-drive variant of spread_mid: 3 differential-drive robots, 3 goals, K=2.

Run headless as a script to train it with its defaults: `python tasks/spread_mid_diffdrive.py`
(the same as `mh-mujoco train spread_mid_diffdrive --algo mhddpg`; pass --algo / --episodes to change them).
"""

from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="spread_mid_diffdrive",
    arena="mid",
    robot="diff_drive",
    num_robots=3,
    num_goals=3,
    levels=(LevelSpec(sensitivity=5.0, horizon=8), LevelSpec(sensitivity=30.0, horizon=5)),
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
