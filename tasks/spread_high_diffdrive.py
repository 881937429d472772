"""Diff-drive variant of spread_high: 3 differential-drive robots, 3 goals, K=2.

`python tasks/spread_high_diffdrive.py [train flags]` trains it headless (MH-DDPG unless --algo says otherwise).
"""

from mh_mujoco.task import spread_task

TASK = spread_task(name="spread_high_diffdrive", arena="high", robot="diff_drive")

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
