"""Paper setting, high complexity: 3 point-mass robots, 3 goals, obstacles forming detours and narrow passages, K=2.

`python tasks/spread_high.py [train flags]` trains it headless (MH-DDPG unless --algo says otherwise).
"""

from mh_mujoco.task import spread_task

TASK = spread_task(name="spread_high", arena="high", robot="point_mass")

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
