"""The "geodesic" goal distance (RewardSpec.goal_distance, mh_mujoco/sim/geodesic.py): the
straight line where it is free, the way round where an obstacle is in it, 0 at the goal; held
to path lengths computed by hand (a hand-made grid, an inline arena with a divider)."""

import dataclasses

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.sim.geodesic import OCTILE_BOUND, GoalDistance
from mh_mujoco.sim.grid import FreeSpaceGrid
from mh_mujoco.task import TaskError, TaskSpec, load_task

RESOLUTION = 0.05


def walled_grid() -> FreeSpaceGrid:
    """A 2 x 2 m square ([-1, 1]^2) with a wall along x = 0 from the bottom up to y = 0.5."""
    cells = int(round(2.0 / RESOLUTION))
    origin = np.array([-1.0 + RESOLUTION / 2] * 2)
    centres = origin[0] + RESOLUTION * np.arange(cells)
    x, y = np.meshgrid(centres, centres, indexing="xy")  # [iy, ix]
    free = ~((np.abs(x) < 0.1) & (y < 0.5))
    return FreeSpaceGrid(origin=origin, resolution=RESOLUTION, free=free, clearance=0.0)


def test_the_straight_line_where_it_is_free_and_the_way_round_behind_a_wall():
    distance = GoalDistance(walled_grid())
    goals = np.array([[[0.5, -0.5], [-0.6, 0.8]]])  # (B=1, M=2, 2)
    distance.set_goals(goals)
    robots = np.array([[[0.6, -0.1], [-0.5, -0.5]]])  # (1, N=2, 2)
    d = distance(robots)
    straight = np.linalg.norm(robots[:, :, None] - goals[:, None], axis=-1)
    # robot 0 sees goal 0 in the open: its distance is the straight line
    assert d[0, 0, 0] == pytest.approx(straight[0, 0, 0], abs=1e-9)
    # robot 1 is behind the wall from goal 0: round the wall's top corners (-+0.1, 0.5) the
    # path is 2 x hypot(0.4, 1.0) + 0.2 = 2.35 m against 1.0 m straight; the grid's path is at
    # most OCTILE_BOUND longer, and d = |p - g| + G - OCTILE_BOUND x (straight, 1 m)
    around = 2 * np.hypot(0.4, 1.0) + 0.2
    assert around - (OCTILE_BOUND - 1) <= d[0, 1, 0] <= around * OCTILE_BOUND
    # robot 1 to goal 1 (on its side of the wall) has a free line: the straight line again
    assert d[0, 1, 1] == pytest.approx(straight[0, 1, 1], rel=0.03)


def test_zero_at_the_goal_and_continuous():
    distance = GoalDistance(walled_grid())
    goals = np.array([[[0.2, 0.1]]])  # beside the wall: the grid there is blocked
    distance.set_goals(goals)
    assert distance(goals)[0, 0, 0] == pytest.approx(0.0, abs=1e-12)
    straight_of = lambda path: np.linalg.norm(path - goals[0, 0], axis=-1)  # noqa: E731
    for xs in (np.linspace(-0.9, -0.15, 376), np.linspace(0.15, 0.9, 376)):  # beside the wall
        path = np.stack((xs, np.full(len(xs), -0.6)), axis=-1)
        d = distance(path[None])[0, :, 0]
        # a 2 mm move never changes d by more than a few mm: no jumps at cell borders
        assert np.abs(np.diff(d)).max() <= 3 * 0.002
    # behind the wall (left of it) the distance is far above the straight line
    left = np.stack((np.linspace(-0.9, -0.2, 50), np.full(50, -0.6)), axis=-1)
    assert (distance(left[None])[0, :, 0] > straight_of(left) + 0.5).all()


def test_batched_envs_have_their_own_goals():
    distance = GoalDistance(walled_grid())
    goals = np.array([[[0.5, -0.5]], [[-0.5, -0.5]]])  # env 1's goal is env 0's mirror
    distance.set_goals(goals)
    robots = np.array([[[-0.5, -0.5]], [[0.5, -0.5]]])
    d = distance(robots)
    assert d[0, 0, 0] == pytest.approx(d[1, 0, 0], rel=0.02)
    assert d[0, 0, 0] > 2.0
    assert distance.cached_fields == 2
    distance.set_goals(goals[::-1])  # the same goal cells: nothing new to compute
    assert distance.cached_fields == 2


def _with_geodesic(name: str):
    task = load_task(name)
    return dataclasses.replace(
        task, reward=dataclasses.replace(task.reward, goal_distance="geodesic")
    )


DOOR_ARENA = """<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="2 1 0.1"/>
    <site name="bounds" type="box" size="2 1 0.01"/>
    <site name="spawn_region" type="box" pos="-0.975 -0.525 0" size="0.2 0.2 0.01"/>
    <site name="goal_region" type="box" pos="{goal} 0" size="0.2 0.2 0.01"/>
    <body name="walls">
      <geom name="wall_south" type="box" pos="0 -1.05 0.15" size="2.1 0.05 0.15"/>
      <geom name="wall_north" type="box" pos="0 1.05 0.15" size="2.1 0.05 0.15"/>
      <geom name="wall_west" type="box" pos="-2.05 0 0.15" size="0.05 1.1 0.15"/>
      <geom name="wall_east" type="box" pos="2.05 0 0.15" size="0.05 1.1 0.15"/>
    </body>
    <body name="obstacles">
      <geom name="divider" type="box" pos="0 -0.3 0.15" size="0.05 0.7 0.15"/>
    </body>
  </worldbody>
</mujoco>
"""
"""A 4 x 2 m room split by a divider (x in [-0.05, 0.05], from the south wall up to y = 0.4;
the door above it); robots spawn left of it, low; the goal region is `goal` (its centre)."""
CLEARANCE = 0.12  # m: the planner keeps a robot's centre this far from obstacles (arena rules)


def way_over_the_divider(point: np.ndarray) -> np.ndarray:
    """(B,) the shortest way from `point` (B, 2), left of the divider and below its top, to
    the top of the divider's clearance zone (0, 0.4 + CLEARANCE): the tangent to the zone's
    rounded corner (a circle of radius CLEARANCE about (-0.05, 0.4)), the arc over it to its
    top, then 0.05 m along the flat top."""
    centre = np.array([-0.05, 0.4])
    away = point - centre
    far = np.linalg.norm(away, axis=-1)
    tangent = np.sqrt(far**2 - CLEARANCE**2)
    towards = np.arctan2(away[:, 1], away[:, 0]) % (2 * np.pi)  # in (pi / 2, 3 pi / 2) here
    touch = towards - np.arccos(CLEARANCE / far)  # where the tangent meets the circle
    return tangent + CLEARANCE * (touch - np.pi / 2) + 0.05


@pytest.mark.parametrize("behind", [True, False])
def test_env_reward_is_minus_the_hand_computed_way_round_a_divider(tmp_path, behind):
    """One robot, one goal, per-robot credit: its reward is minus its distance to the goal,
    |p - g| + max(0, G - OCTILE_BOUND |p - g|) (sim/geodesic.py) with G the grid's path
    length. With the goal behind the divider the shortest path L goes over the divider's
    rounded top, computed here in closed form; G lies between L and OCTILE_BOUND L (an
    8-connected path) but for a cell's snapping. With the goal on the robot's side the line
    is free and the reward is minus the straight distance, exactly."""
    arena = tmp_path / "door.xml"
    arena.write_text(DOOR_ARENA.format(goal="0.975 -0.525" if behind else "-0.975 0.6"))
    reward = dataclasses.replace(
        load_task("spread_low_matched").reward, goal_distance="geodesic", target_bonus=0.0
    )
    task = TaskSpec(name="door", arena=str(arena), num_robots=1, num_goals=1, reward=reward)
    env = mh_mujoco.make_env(task, num_envs=16, seed=0, flat=True)
    env.reset(seed=1)
    robot, goal = env.real.positions()[:, 0], env.goals[:, 0]  # (B, 2) as sampled
    paid = -env.step(np.zeros((16, 1, 5))).reward[:, 0]
    np.testing.assert_allclose(env.real.positions()[:, 0], robot, atol=1e-3)  # at rest
    straight = np.linalg.norm(robot - goal, axis=-1)
    if not behind:
        np.testing.assert_allclose(paid, straight, rtol=1e-5, atol=1e-3)
        return
    mirrored = goal * np.array([-1.0, 1.0])  # the way down to the goal, by symmetry
    shortest = way_over_the_divider(robot) + way_over_the_divider(mirrored)
    low = straight + shortest - OCTILE_BOUND * straight
    high = straight + OCTILE_BOUND * shortest - OCTILE_BOUND * straight
    cell = RESOLUTION  # the grid snaps the ends to cell centres
    assert ((low - cell <= paid) & (paid <= high + cell)).all(), np.stack((low, paid, high))
    assert (paid > straight + 0.5).all()  # far from the straight line's 1.8-2.3 m


def test_open_arena_matches_the_euclidean_reward():
    plain, geodesic = load_task("spread_low_matched"), _with_geodesic("spread_low_matched")
    rewards_of = []
    for task in (plain, geodesic):
        env = mh_mujoco.make_env(task, num_envs=16, seed=0, flat=True)
        env.reset(seed=2)
        rng = np.random.default_rng(0)
        rewards_of.append(
            np.stack([env.step(rng.uniform(size=(16, 3, 5))).reward for _ in range(8)])
        )
    # no obstacles: the distances differ only for robots grazing the walls (inside the
    # clearance), by centimetres; a near-tie matching may then flip, which moves the robots'
    # own terms but not their sum (the least total distance)
    total = [r.sum(axis=-1) for r in rewards_of]
    assert np.abs(total[0] - total[1]).max() < 0.1
    assert np.median(np.abs(rewards_of[0] - rewards_of[1])) < 1e-6


def test_bad_goal_distance_is_refused():
    task = load_task("spread_low")
    with pytest.raises(TaskError, match="goal_distance"):
        dataclasses.replace(
            task, reward=dataclasses.replace(task.reward, goal_distance="manhattan")
        )
