"""The "path" goal and subgoal views and the "geodesic" subgoal distance (TaskSpec.goal_view,
TaskSpec.subgoal_view, RewardSpec.subgoal_distance): a robot is shown the path length and the
way round obstacles (held to hand-computed shortest paths), the same pair as the straight
line's where that line is free, and a level 0 that steers along what it is shown reaches
subgoals behind barriers."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_geodesic import CLEARANCE, DOOR_ARENA, RESOLUTION, walled_grid, way_over_the_divider

import mh_mujoco
from mh_mujoco.env import polar
from mh_mujoco.sim.geodesic import OCTILE_BOUND, GoalDistance
from mh_mujoco.sim.robots import action_from_command, command_from_velocity
from mh_mujoco.task import TaskError, TaskSpec, load_task

ROOT = Path(__file__).resolve().parents[1]


def test_the_way_is_the_straight_direction_in_the_open_and_round_a_wall_behind_it():
    distance = GoalDistance(walled_grid())  # wall along x = 0 from the bottom up to y = 0.5
    goals = np.array([[[0.5, -0.5]]])
    distance.set_goals(goals)
    robots = np.array([[[0.6, 0.3], [-0.5, -0.5]]])  # in the open; behind the wall
    way = distance.descent(robots)[0, :, 0]
    straight = (goals[0, 0] - robots[0, 0]) / np.linalg.norm(goals[0, 0] - robots[0, 0])
    np.testing.assert_allclose(way[0], straight, atol=1e-12)
    # behind the wall the way leads up round its top end (0, 0.5), not straight into it
    assert way[1, 1] > 0.7 and abs(way[1, 0]) < 0.7
    np.testing.assert_allclose(np.linalg.norm(way, axis=-1), 1.0, atol=1e-9)


def test_walking_the_way_gets_round_the_wall_to_the_goal():
    distance = GoalDistance(walled_grid())
    goal = np.array([[[0.5, -0.5]]])
    position = np.array([[[-0.5, -0.5]]])
    walked = 0.0
    for _ in range(400):  # 1 cm steps along the way
        step = 0.01 * distance.descent(position, goal)[:, :, 0]
        assert walled_grid().is_free(position + step).all()  # never into the wall
        position = position + step
        walked += 0.01
        if np.linalg.norm(position - goal) < 0.02:
            break
    assert np.linalg.norm(position - goal) < 0.02
    # the way round the wall's top corners is 2 x hypot(0.4, 1.0) + 0.2 = 2.35 m
    assert 2.3 < walked < 2.6


WALL_CORNERS = np.array([[-0.1, 0.5], [0.1, 0.5]])  # the top corners of walled_grid's wall


def crosses_the_wall(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the segment a-b passes through walled_grid's wall (|x| < 0.1, y < 0.5)."""
    points = a + np.linspace(0.0, 1.0, 2001)[:, None] * (b - a)
    return bool(((np.abs(points[:, 0]) < 0.1 - 1e-9) & (points[:, 1] < 0.5 - 1e-9)).any())


def shortest_path(a: np.ndarray, b: np.ndarray) -> float:
    """The shortest path from a to b round walled_grid's wall, by hand: the visibility graph
    of a, b and the wall's two top corners (a shortest path bends only at corners)."""
    nodes = [a, b, *WALL_CORNERS]
    way = np.full((4, 4), np.inf)
    for i, j in np.ndindex(4, 4):
        if i != j and not crosses_the_wall(nodes[i], nodes[j]):
            way[i, j] = np.linalg.norm(nodes[i] - nodes[j])
    best = way[0].copy()
    best[0] = 0.0
    for _ in range(3):  # relax over paths of up to 3 legs
        best = np.minimum(best, (best[:, None] + way).min(axis=0))
    return float(best[1])


def clear_of_the_wall(rng: np.random.Generator, shape: tuple) -> np.ndarray:
    """Uniform points in [-0.9, 0.9]^2 at least 0.1 m from walled_grid's wall."""
    points = rng.uniform(-0.9, 0.9, shape)
    while (near := (np.abs(points[..., 0]) < 0.2) & (points[..., 1] < 0.6)).any():
        points[near] = rng.uniform(-0.9, 0.9, (int(near.sum()), 2))
    return points


def expect_hand_lengths(found: np.ndarray, robots: np.ndarray, goals: np.ndarray) -> None:
    """`found` (B, N, M) distances lie where the hand's shortest paths L put them: d = |p - g|
    where the line is free, and |p - g| + G - OCTILE_BOUND |p - g| with G, the grid's
    8-connected path, between L and OCTILE_BOUND L, where the wall is in the way."""
    shortest = np.array(
        [[[shortest_path(r, g) for g in goals[b]] for r in robots[b]] for b in range(len(goals))]
    )
    straight = np.linalg.norm(robots[:, :, None] - goals[:, None], axis=-1)
    low = np.maximum(straight, straight + shortest - OCTILE_BOUND * straight)
    high = straight + OCTILE_BOUND * shortest - OCTILE_BOUND * straight
    assert ((low - 1e-6 <= found) & (found <= high + RESOLUTION)).all(), (low, found, high)
    free = shortest < straight + 1e-9
    np.testing.assert_allclose(found[free], straight[free], atol=1e-9)
    assert free.any() and (found > straight + 0.2).any()  # both kinds occur


def test_any_goals_and_the_reset_goals_give_the_hand_computed_lengths_and_the_cache_keeps():
    distance = GoalDistance(walled_grid())
    rng = np.random.default_rng(0)
    goals = clear_of_the_wall(rng, (4, 3, 2))
    robots = clear_of_the_wall(rng, (4, 2, 2))
    distance.set_goals(goals)
    before = distance(robots)
    expect_hand_lengths(before, robots, goals)
    expect_hand_lengths(distance.to(robots, goals), robots, goals)
    many, others = clear_of_the_wall(rng, (50, 6, 2)), clear_of_the_wall(rng, (50, 2, 2))
    expect_hand_lengths(distance.to(others, many), others, many)  # grows the cache many times
    assert distance.cached_fields > 100
    np.testing.assert_allclose(distance(robots), before, atol=1e-12)  # earlier rows intact


def with_options(name, **task_fields):
    task = load_task(name)
    reward = task_fields.pop("reward", {})
    return dataclasses.replace(
        task, reward=dataclasses.replace(task.reward, **reward), **task_fields
    )


def test_level_0_sees_the_path_to_its_subgoal_and_is_paid_by_its_length():
    task = with_options(
        "spread_high_nearest_rays", subgoal_view="path", reward={"subgoal_distance": "geodesic"}
    )
    env = mh_mujoco.make_env(task, num_envs=4, seed=0)
    env.reset(seed=0)
    env.step(np.zeros((4, 3, 5)))  # the top level's step sets the subgoals
    assert env.acting_level == 0
    positions = env.real.positions()
    # subgoals: robot 0's straight above it behind the upper barrier (y = 0.3), the others'
    # just beside them in the open
    subgoals = positions + np.array([0.0, 0.05])
    subgoals[:, 0] = [-0.5, 0.8]
    positions[:, 0] = [-0.5, -0.1]  # between the barrier rows, under the upper one
    env.real.reset(np.arange(4), positions, env.goals, None)
    env.subgoals[0][:] = subgoals
    env._cached_obs = None
    obs = env.observe(0)
    straight = polar(positions, subgoals[:, env._own_first])
    # the others' subgoals are in the open: the pairs are the straight line's
    np.testing.assert_allclose(obs[:, 1:, 4:6], straight[:, 1:, 0], atol=1e-5)
    # robot 0's is behind the barrier: a longer way that does not lead straight up into it
    assert (obs[:, 0, 4] > straight[:, 0, 0, 0] + 0.5).all()
    assert (np.abs(np.cos(obs[:, 0, 5])) > 0.5).all()  # sideways to an end of the barrier
    # the reward is the path length to the subgoal after the step (robot 0 touches nothing)
    step = env.step(np.zeros((4, 3, 5)))
    paths = GoalDistance(env._paths.grid)
    after = env.real.positions()
    expected = paths.to(after[:, :1], subgoals[:, :1])[:, 0, 0]
    np.testing.assert_allclose(step.reward[:, 0], -expected, atol=1e-4)


def test_the_top_level_sees_the_path_to_the_goals_in_the_goal_order():
    task = with_options("spread_high_nearest_rays", goal_view="path", goal_order="fixed")
    env = mh_mujoco.make_env(task, num_envs=3, seed=1, flat=True)
    obs = env.reset(seed=1)
    paths = GoalDistance(env._paths.grid)
    paths.set_goals(env.goals)
    positions = env.real.positions()
    way = paths.descent(positions)
    np.testing.assert_allclose(obs[..., 4:10:2], paths(positions), atol=1e-4)
    np.testing.assert_allclose(obs[..., 5:10:2], np.arctan2(way[..., 1], way[..., 0]), atol=1e-4)
    # from the spawn side every goal is behind a barrier: longer than the straight line
    straight = polar(positions, np.broadcast_to(env.goals[:, None], (3, 3, 3, 2)))[..., 0]
    assert (obs[..., 4:10:2] > straight + 0.2).any()


@pytest.mark.parametrize("behind", [True, False])
def test_the_path_view_shows_the_hand_computed_way_over_a_divider(tmp_path, behind):
    """The flat task's path view of one goal (test_geodesic's inline arena with a divider):
    behind the divider the distance shown follows the hand-computed shortest path L over the
    divider's rounded top (as the geodesic reward does) and the angle leads up over it, at
    least as steeply as the tangent to its rounded corner (the grid's 8-connected field turns
    it up to 20 degrees steeper), never straight at the goal; on the robot's side of the
    divider the pair is the straight line's."""
    arena = tmp_path / "door.xml"
    arena.write_text(DOOR_ARENA.format(goal="0.975 -0.525" if behind else "-0.975 0.6"))
    task = TaskSpec(name="door", arena=str(arena), num_robots=1, num_goals=1, goal_view="path")
    env = mh_mujoco.make_env(task, num_envs=16, seed=0, flat=True)
    shown = env.reset(seed=1)[:, 0, 4:6].astype(np.float64)  # (B, 2): distance, angle
    robot, goal = env.real.positions()[:, 0], env.goals[:, 0]
    delta = goal - robot
    straight = np.stack((np.linalg.norm(delta, axis=-1), np.arctan2(delta[:, 1], delta[:, 0])), -1)
    if not behind:
        np.testing.assert_allclose(shown, straight, atol=1e-5)
        return
    shortest = way_over_the_divider(robot) + way_over_the_divider(goal * np.array([-1.0, 1.0]))
    length = straight[:, 0]
    low = length + shortest - OCTILE_BOUND * length
    high = length + OCTILE_BOUND * shortest - OCTILE_BOUND * length
    assert ((low - RESOLUTION <= shown[:, 0]) & (shown[:, 0] <= high + RESOLUTION)).all()
    # the tangent from the robot to the rounded corner (radius CLEARANCE about (-0.05, 0.4))
    away = robot - np.array([-0.05, 0.4])
    far = np.linalg.norm(away, axis=-1)
    touch = np.arctan2(away[:, 1], away[:, 0]) % (2 * np.pi) - np.arccos(CLEARANCE / far)
    point = np.array([-0.05, 0.4]) + CLEARANCE * np.stack((np.cos(touch), np.sin(touch)), -1)
    tangent = np.arctan2(point[:, 1] - robot[:, 1], point[:, 0] - robot[:, 0])
    assert (tangent - np.radians(10) <= shown[:, 1]).all() and (shown[:, 1] < np.pi / 2).all()
    assert (shown[:, 1] > straight[:, 1] + np.radians(35)).all()  # turned well off the line


def scripted_success(task, episodes=64, seed=100000):
    """A scripted stack: each abstract robot moves straight at its own goal (goal order
    "matched": the first pair), each real robot steers along the pair of its own subgoal
    with a PD law. Returns the success rate."""
    env = mh_mujoco.make_env(task, num_envs=episodes, seed=seed)
    env.reset(seed=seed)
    top_speed = env.scene.robot.top_speed(env.task.levels[0].sensitivity)
    while True:
        level = env.acting_level
        obs = env.observe(level).astype(np.float64)
        way = np.stack((np.cos(obs[..., 5]), np.sin(obs[..., 5])), -1) * obs[..., 4:5]
        if level > 0:
            u = way / env.abstract[level - 1].step_size
            action = action_from_command(u / np.maximum(1.0, np.abs(u).max(-1, keepdims=True)))
        else:
            _, velocity = env.level_state(0)
            desired = 3.0 * way - 0.3 * velocity
            speed = np.linalg.norm(desired, axis=-1, keepdims=True)
            desired *= np.minimum(1.0, 0.75 * top_speed / np.maximum(speed, 1e-9))
            action = command_from_velocity(desired + 1.5 * (desired - velocity), top_speed)
        step = env.step(action)
        if step.episode_end:
            return float(step.episode["success"].mean())


def test_a_level_0_that_follows_the_path_view_reaches_subgoals_behind_the_barriers():
    straight = with_options("spread_high_nearest_rays", goal_order="matched")
    path = dataclasses.replace(straight, subgoal_view="path")
    assert scripted_success(straight) <= 0.05  # straight at the subgoal: stuck on the barriers
    assert scripted_success(path) >= 0.8  # measured 0.915 on 200 episodes


@pytest.mark.parametrize(
    "change", [{"goal_view": "map"}, {"subgoal_view": "geodesic"}, {"reward": {"subgoal_distance": "path"}}]
)  # fmt: skip
def test_unknown_values_are_refused(change):
    with pytest.raises(TaskError, match="valid: "):
        with_options("spread_low", **change)


def test_a_bad_view_on_the_command_line_exits_2_in_one_line(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", "train", "spread_low", "--algo", "mhddpg", "--episodes", "8",
         "--no-progress", "--set", "task.subgoal_view=map", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "subgoal_view" in lines[0] and "straight, path" in lines[0]
    assert not (tmp_path / "run").exists()


def test_a_path_view_env_passes_pettingzoos_api_checks_and_stays_in_its_space():
    from pettingzoo.test import parallel_api_test

    task = with_options(
        "spread_high_nearest_rays", goal_view="path", reward={"goal_distance": "geodesic"}
    )
    parallel_api_test(mh_mujoco.parallel_env(task), num_cycles=40)
    env = mh_mujoco.make_env(dataclasses.replace(task, subgoal_view="path"), num_envs=8, seed=2)
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    for _ in range(12):
        level = env.acting_level
        low, high = env.obs_bounds(level)
        obs = env.observe(level)
        assert ((obs >= low) & (obs <= high)).all()
        env.step(rng.uniform(0, 1, (8, 3, 5)))


def stack_figures(*task_set, extra=()):
    """The stack's figures in mid with these `--task-set` pairs and `extra` flags."""
    args = [part for pair in task_set for part in ("--task-set", pair)] + list(extra)
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "parts.py"), "stack", "spread_mid_nearest_rays", "--num-envs", "32",
         "--eval-episodes", "32", "--task-set", "goal_order=matched", *args],
        capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    return json.loads(result.stdout)


def test_the_scripted_stack_of_tools_parts_covers_mid_with_the_path_view_only():
    straight, path = stack_figures(), stack_figures("subgoal_view=path")
    assert straight["plan_success"] == path["plan_success"] == 1.0  # a perfect free plan
    assert straight["success"] <= 0.35 and path["success"] >= 0.85  # 15.5 / 98.5 % on 200
    assert path["obstacle_hits_mean"] < straight["obstacle_hits_mean"] / 5


def test_the_stack_runs_under_other_horizons_and_refuses_a_bad_hierarchy_in_one_line():
    """`tools/parts.py --levels`: the figures are made under the hierarchy asked for, and a
    malformed one exits 2 with one line."""
    figures = stack_figures("subgoal_view=path", extra=("--levels", "10x4:15"))
    assert figures["levels"] == [[4, 5.0], [10, 15.0]]  # level 0 first, mu_0 kept
    assert figures["plan_success"] == 1.0  # the same reach per episode: the plan still arrives
    for bad, fragment in (("10x4", "--levels"), ("10x4:15,15", "--levels"), ("10x0:15", "horizon")):
        result = subprocess.run(
            [sys.executable, str(ROOT / "tools" / "parts.py"), "stack", "spread_mid_nearest_rays",
             "--num-envs", "4", "--eval-episodes", "4", "--levels", bad],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2, result.stderr
        assert len(lines) == 1 and fragment in lines[0], lines
