"""Training across arenas (`TaskSpec.training_arenas`): one arena per round, drawn from the
seed and the round alone; bad arenas refused before a run dir exists; the path-field cache
held to its cap without changing a distance."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mh_mujoco.cli import main
from mh_mujoco.learn.profiles import PROFILES
from mh_mujoco.learn.run import Run, training_arena
from mh_mujoco.sim.arena import load_arena
from mh_mujoco.sim.geodesic import GoalDistance
from mh_mujoco.sim.grid import free_space_grid
from mh_mujoco.task import ARENAS_DIR, load_task

TASK_FILE = """
from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="arenas_tiny", arena="low", num_robots=2, num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=3), LevelSpec(sensitivity=30.0, horizon=2)),
)
"""


@pytest.fixture(scope="module")
def task_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("task") / "arenas_tiny.py"
    path.write_text(TASK_FILE)
    return path


def train(task_file: Path, out: Path, episodes: int, *extra: str) -> int:
    argv = ["train", str(task_file), "--algo", "mhddpg", "--episodes", str(episodes)]
    argv += ["--num-envs", "8", "--seed", "3", "--out", str(out), "--no-progress", *extra]
    return main(argv)


def rows(run_dir: Path) -> list[dict]:
    with (run_dir / "metrics.csv").open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(handle)]


def test_the_draws_depend_on_seed_and_round_alone():
    draws = [training_arena(3, r, 4) for r in range(400)]
    assert draws == [training_arena(3, r, 4) for r in range(400)]
    assert set(draws) == {0, 1, 2, 3}
    assert np.bincount(draws).min() > 60  # about uniform: 100 each
    assert draws != [training_arena(4, r, 4) for r in range(400)]


def test_the_curriculum_opens_the_arenas_in_their_order():
    curriculum = 120  # 4 arenas: arena k opens at round 30 k
    draws = [training_arena(3, r, 4, curriculum) for r in range(600)]
    assert set(draws[:30]) == {0}
    assert set(draws[30:60]) == {0, 1}
    assert set(draws[60:90]) == {0, 1, 2}
    assert set(draws[90:]) == {0, 1, 2, 3}
    # once every arena is open it draws as without the curriculum
    assert draws[120:] == [training_arena(3, r, 4) for r in range(120, 600)]


@pytest.mark.parametrize(
    "changes",
    [{"arena_curriculum_rounds": 10}, {"arena_curriculum_rounds": -1, "training_arenas": ("low",)}],
)
def test_a_curriculum_needs_training_arenas_and_a_count(task_file, changes):
    from mh_mujoco.task import TaskError

    with pytest.raises(TaskError, match="arena_curriculum_rounds must be >= 0"):
        dataclasses.replace(load_task(task_file), **changes)


def test_a_curriculum_run_plays_the_first_arena_first(task_file, tmp_path):
    task = dataclasses.replace(
        load_task(task_file), training_arenas=("low", "high"), arena_curriculum_rounds=4
    )
    run = Run(task, "mhddpg", PROFILES["paper"], seed=3, num_envs=4)
    arenas = []
    for _ in range(2):
        run.play_round()
        arenas.append(run.env.task.arena)
    assert arenas == ["low", "low"]  # rounds 0 and 1 of 4: only the first arena is open


def test_train_in_one_arena_also_drops_the_curriculum(tmp_path):
    from mh_mujoco.learn.commands import arena_overrides

    path = tmp_path / "curriculum_tiny.py"
    path.write_text(
        TASK_FILE.replace(
            "num_goals=2,",
            'num_goals=2, training_arenas=("low", "mid"), arena_curriculum_rounds=8,',
        )
    )
    assert load_task(path).arena_curriculum_rounds == 8
    changes = arena_overrides(str(path), "high")
    assert changes == {
        "task.arena": "high",
        "task.training_arenas": "",
        "task.arena_curriculum_rounds": 0,
    }


def test_each_round_plays_its_drawn_arena(task_file):
    task = dataclasses.replace(load_task(task_file), training_arenas=("low", "mid", "high"))
    run = Run(task, "mhddpg", PROFILES["paper"], seed=3, num_envs=4)
    assert [env.task.arena for env in run.training_envs] == ["low", "mid", "high"]
    for round_index in range(6):
        run.play_round()
        expected = run.training_envs[training_arena(3, round_index, 3)]
        assert run.env is expected
        # the robots ended inside the playable bounds of the arena the round played
        bounds = expected.arena.bounds
        positions = expected.real.positions()
        assert (positions >= bounds[0] - 1e-6).all() and (positions <= bounds[1] + 1e-6).all()


def test_a_run_across_arenas_differs_from_one_arena_and_resumes_exactly(task_file, tmp_path):
    sets = ["--set", "task.training_arenas=low,mid,high"]
    one, many = tmp_path / "one", tmp_path / "many"
    assert train(task_file, one, 32) == 0
    assert train(task_file, many, 32, *sets) == 0
    assert rows(one) != rows(many)
    resumed = tmp_path / "resumed"
    assert train(task_file, resumed, 20, *sets) == 0
    assert train(task_file, resumed, 32, "--resume", *sets) == 0
    assert rows(resumed) == rows(many)


def test_a_bad_training_arena_is_refused_before_a_run_dir_exists(task_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert train(task_file, out, 8, "--set", "task.training_arenas=low,no_such_arena") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "no_such_arena" in err[0], err
    assert not out.exists()


def test_the_path_cache_is_capped_and_distances_do_not_change():
    arena = load_arena(ARENAS_DIR / "high.xml")
    grid = free_space_grid(arena, clearance=0.15)
    capped, free = GoalDistance(grid, max_cached_mb=0.5), GoalDistance(grid)
    row_bytes = grid.free.size * 4
    cap_rows = int(0.5 * 2**20 // row_bytes)
    rng = np.random.default_rng(0)
    low, high = arena.bounds[0] + 0.2, arena.bounds[1] - 0.2
    for _ in range(12):
        goals = rng.uniform(low, high, size=(16, 3, 2))
        positions = rng.uniform(low, high, size=(16, 3, 2))
        capped.set_goals(goals)
        free.set_goals(goals)
        assert capped.cached_fields <= cap_rows + goals.shape[0] * goals.shape[1]
        np.testing.assert_array_equal(capped(positions), free(positions))
    assert free.cached_fields > cap_rows + 48  # the uncapped cache did grow past the cap


def test_arena_files_in_set_changes_are_kept_as_absolute_paths(tmp_path, monkeypatch):
    """`--set task.training_arenas=low,mine.xml` (and `task.arena=mine.xml`) keep the file as
    its absolute path, as `train --arena` does, so that a run's config.json finds it from any
    working directory; names stay names."""
    from mh_mujoco.learn.overrides import parse_overrides

    monkeypatch.chdir(tmp_path)
    changes = parse_overrides(["task.training_arenas=low, arenas/mine.xml", "task.arena=x.xml"])
    assert changes["task.training_arenas"] == f"low,{tmp_path / 'arenas' / 'mine.xml'}"
    assert changes["task.arena"] == str(tmp_path / "x.xml")
    assert parse_overrides(["task.training_arenas=low,mid"]) == {"task.training_arenas": "low,mid"}
    assert parse_overrides(["reward.credit=shared"]) == {"reward.credit": "shared"}
