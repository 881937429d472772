"""spread_mid_nearest_rays with the path view of subgoals: level 0 is shown the way round obstacles.

The same arena, robots, goals, hierarchy, episode and success test as `spread_mid`, and the
options of `spread_mid_nearest_rays` (docs/MODEL.md, "Options"): the matched per-robot goal
term, the goals nearest-first (no robot is told its goal), a bonus of 1.0 at the target and 8
range rays of 1 m on the real robots. Added:
- subgoal_view "path": each real robot observes its subgoal (and the other robots') as the
  length of the shortest path through the arena's free space and the bearing of the way along
  it, instead of the straight line's distance and angle (docs/MODEL.md, "Path views"). The
  top level keeps the paper's free, obstacle-blind moves and straight view, so subgoals may
  lie behind a barrier; the view shows level 0 the way there. The env does the path planning
  a robot with a map would do: results that use it name it;
- subgoal_distance "geodesic": level 0 is paid by that path length to its subgoal, so going
  round a barrier is not paid less than pressing on it.
Return and success are scored as in `spread_mid` (the coverage task).

`python tasks/spread_mid_nearest_path.py [train flags]` trains it headless (MH-DDPG by default).
"""

from mh_mujoco.task import RangeSensing, RewardSpec, spread_task

TASK = spread_task(
    name="spread_mid_nearest_path",
    arena="mid",
    robot="point_mass",
    reward=RewardSpec(
        goal_term="matched", credit="per_robot", target_bonus=1.0, subgoal_distance="geodesic"
    ),
    goal_order="nearest",
    sensing=RangeSensing(num_rays=8, max_range=1.0, levels=(0,)),
    subgoal_view="path",
)

if __name__ == "__main__":
    from mh_mujoco.cli import run_task_script

    run_task_script(TASK)
