"""Ablation of spread_low_matched: the matched per-robot reward, but the paper's goal order.

As `spread_low_matched` (robot i rewarded by -d(robot_i, m(i)) under the least-total-distance
assignment at the start of each step; per-robot credit below the top), except that every robot
observes the goals in their own fixed order, as in the paper: the robots must work out the
assignment themselves. Comparing the two shows what handing them the assignment is worth.

`python tasks/spread_low_matched_reward.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RewardSpec, spread_task

TASK = spread_task(
    name="spread_low_matched_reward",
    arena="low",
    robot="point_mass",
    reward=RewardSpec(goal_term="matched", credit="per_robot"),
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
