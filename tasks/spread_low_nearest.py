"""spread_low without the env's assignment: the goals nearest-first, with a bonus at the goal.

The same arena, robots, goals, hierarchy, episode and success test as `spread_low`; changed
(docs/MODEL.md, "Options"):
- the top-level goal term is "matched" with per-robot credit, as in `spread_low_matched`:
  robot i is rewarded by -d(robot_i, m(i)), m the least-total-distance assignment of robots to
  goals at the start of the step, and each lower-level robot by its own subgoal distance;
- goal_order "nearest": robot i observes the goals sorted by its own distance, nearest first.
  No robot is told its goal: who covers which is left to the learners;
- target_bonus 1.0: +1 for a robot in a step that ends with it within the success radius of
  its own target (its matched goal at the top, its subgoal below).
Return and success are scored as in `spread_low` (the coverage task).

`python tasks/spread_low_nearest.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RewardSpec, spread_task

TASK = spread_task(
    name="spread_low_nearest",
    arena="low",
    robot="point_mass",
    reward=RewardSpec(goal_term="matched", credit="per_robot", target_bonus=1.0),
    goal_order="nearest",
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
