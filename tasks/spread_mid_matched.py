"""spread_mid with the learning options of docs/MODEL.md that the `strong` runs use.

The same arena, robots, goals, hierarchy, episode and success test as `spread_mid`; changed:
- the top-level goal term is "matched" with per-robot credit: robot i is rewarded by
  -d(robot_i, m(i)), m the least-total-distance assignment of robots to goals at the start of
  the step, and each lower-level robot by its own subgoal distance;
- goal_order "matched": robot i observes its matched goal first (the env solves the
  assignment; results name it).
Return and success are scored as in `spread_mid` (the coverage task).

`python tasks/spread_mid_matched.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RewardSpec, spread_task

TASK = spread_task(
    name="spread_mid_matched",
    arena="mid",
    robot="point_mass",
    reward=RewardSpec(goal_term="matched", credit="per_robot"),
    goal_order="matched",
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
