"""The heuristic is the oracle that proves each paper arena solvable under our success rule."""

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.evaluate import run_episodes, summarise
from mh_mujoco.policies import HeuristicPolicy, RandomPolicy, assign_goals, geodesic_fields


@pytest.mark.parametrize("task", ["spread_low", "spread_mid", "spread_high"])
def test_heuristic_solves_each_paper_arena(task):
    env = mh_mujoco.make_env(task, num_envs=50, seed=0, flat=True)
    summary = summarise(run_episodes(env, HeuristicPolicy(env), episodes=50, seed=0))
    assert summary["episodes"] == 50
    assert summary["success_rate"] >= 0.8, summary
    random = summarise(
        run_episodes(env, RandomPolicy(np.random.default_rng(0)), episodes=50, seed=0)
    )
    assert random["success_rate"] < summary["success_rate"] - 0.5


@pytest.mark.parametrize("arena", ["low", "mid", "high"])
def test_heuristic_steers_differential_drives_through_each_paper_arena(arena):
    """The oracle proves every shipped diff-drive task solvable: >= 80 % success on 50 fixed
    episodes (pure pursuit with a damped turn rate; steering at the next cell, which turned
    past its aim and cut corners into obstacles, made 22 % in spread_high_diffdrive)."""
    env = mh_mujoco.make_env(f"spread_{arena}_diffdrive", num_envs=50, seed=0, flat=True)
    summary = summarise(run_episodes(env, HeuristicPolicy(env), episodes=50, seed=0))
    assert summary["episodes"] == 50
    assert summary["success_rate"] >= 0.8, summary
    assert summary["obstacle_hits_mean"] < 1.0, summary  # it goes round, not through


def test_heuristic_on_own_arena_beats_random():
    """On the same 20 warehouse episodes the heuristic succeeds where random actions do not,
    and does better in every episode: a higher return and a nearer worst goal."""
    env = mh_mujoco.make_env("warehouse", num_envs=20, seed=0, flat=True)
    heuristic = run_episodes(env, HeuristicPolicy(env), episodes=20, seed=0)
    random = run_episodes(env, RandomPolicy(np.random.default_rng(0)), episodes=20, seed=0)
    summary, baseline = summarise(heuristic), summarise(random)
    assert summary["success_rate"] >= 0.6, summary
    assert summary["success_rate"] >= baseline["success_rate"] + 0.5, (summary, baseline)
    assert summary["coverage"] >= baseline["coverage"] + 0.5, (summary, baseline)
    assert (heuristic["return"] > random["return"]).all(), (heuristic["return"], random["return"])
    assert (heuristic["worst_goal_distance"] < random["worst_goal_distance"]).all()


def test_geodesic_field_goes_round_a_wall():
    free = np.ones((5, 7), dtype=bool)
    free[0:4, 3] = False  # a wall with a gap at the bottom row
    field = geodesic_fields(free, np.array([[0, 0]]), resolution=1.0)[0]
    assert field[0, 0] == 0.0
    # from (0, 6) the path must go down to row 4, through the gap at (4, 3), and back up
    assert field[0, 6] >= 4 + 2 + 4 - 1e-9


def test_assignment_minimises_the_longest_trip():
    distances = np.array([[[1.0, 5.0], [2.0, 1.0]], [[1.0, 2.0], [1.0, 9.0]]])
    np.testing.assert_array_equal(assign_goals(distances), [[0, 1], [1, 0]])
    # more robots than goals: the spare robot gets -1
    spare = assign_goals(np.array([[[1.0], [0.5], [3.0]]]))
    np.testing.assert_array_equal(spare, [[-1, 0, -1]])
