"""Paper setting, low complexity: 3 point-mass robots, 3 goals, no obstacles, K=2 (mu 5, 30).

`python tasks/spread_low.py [train flags]` trains it headless (MH-DDPG unless --algo says otherwise).
"""

from mh_mujoco.task import spread_task

TASK = spread_task(name="spread_low", arena="low", robot="point_mass")

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
