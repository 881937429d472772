"""Diff-drive variant of spread_low: 3 differential-drive robots (two wheels, two casters), 3 goals, K=2.

`python tasks/spread_low_diffdrive.py [train flags]` trains it headless (MH-DDPG unless --algo says otherwise).
"""

from mh_mujoco.task import spread_task

TASK = spread_task(name="spread_low_diffdrive", arena="low", robot="diff_drive")

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
