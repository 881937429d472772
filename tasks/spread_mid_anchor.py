"""Ablation of spread_mid: the same task in anchor mode (HAC-style).

Before every upper-level step the abstract robots are re-synced to the real robots' positions,
so the top level plans from where the real robots are instead of where its own kinematic
robots drifted to (the paper's mode, `spread_mid`). Only MH-DDPG (K=2) sees a difference.

`python tasks/spread_mid_anchor.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import spread_task

TASK = spread_task(name="spread_mid_anchor", arena="mid", robot="point_mass", anchor=True)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
