"""`spread_high_matched` with sliding abstract moves alone (no range sensing) (docs/MODEL.md, "Range sensing" and "Sliding abstract moves").

The same arena, robots, goals, hierarchy, learning options and success test as `spread_high_matched`.

`python tasks/spread_high_matched_slide.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RewardSpec, spread_task

TASK = spread_task(
    name="spread_high_matched_slide",
    arena="high",
    robot="point_mass",
    reward=RewardSpec(goal_term="matched", credit="per_robot"),
    goal_order="matched",
    abstract_moves="slide",
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
