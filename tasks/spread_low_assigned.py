"""Diagnostic variant of spread_low: robot i owns goal i (reward -sum_i d(robot_i, goal_i)).

The same arena, robots, goals, hierarchy and success test as `spread_low`; only the goal term
of the reward changes, from the coverage form (the robots must agree on who covers which goal)
to a fixed assignment. Comparing the two separates the coordination problem from navigation
(docs/RESULTS.md).

`python tasks/spread_low_assigned.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RewardSpec, spread_task

TASK = spread_task(
    name="spread_low_assigned",
    arena="low",
    robot="point_mass",
    reward=RewardSpec(goal_term="assigned"),
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
