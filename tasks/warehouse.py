"""Our own arena: 3 point-mass robots cover 3 goals between warehouse shelf rows (aisles), K=2.

`python tasks/warehouse.py [train flags]` trains it headless (MH-DDPG unless --algo says otherwise).
"""

from mh_mujoco.task import spread_task

TASK = spread_task(name="warehouse", arena="warehouse", robot="point_mass")

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
