"""A run's options are checked once, the same way from every door (--set, flags, a stored
config.json for eval and --resume), before anything is created or changed; and a resume to any
total gives what a straight run gives."""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import pytest
import torch

from mh_mujoco.cli import main

TASK_FILE = """
from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="opt_tiny", arena="low", num_robots=2, num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=3), LevelSpec(sensitivity=30.0, horizon=2)),
)
"""
LEARN_EARLY = ["--set", "learning_starts=24", "--set", "update_every=8", "--set", "batch_size=16"]


@pytest.fixture(scope="module")
def task_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("task") / "opt_tiny.py"
    path.write_text(TASK_FILE)
    return path


def train(task_file: Path, out: Path, episodes: int, *extra: str, algo: str = "mhddpg") -> int:
    argv = ["train", str(task_file), "--algo", algo, "--episodes", str(episodes)]
    argv += ["--num-envs", "8", "--seed", "3", "--out", str(out), "--no-progress", *extra]
    return main(argv)


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def rows(run_dir: Path) -> list[dict]:
    with (run_dir / "metrics.csv").open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(handle)]


@pytest.mark.parametrize(
    "setting, fragment",
    [
        ("update_every=0", "update_every must be in [1,"),
        ("hidden_units=0", "hidden_units must be in [1,"),
        ("buffer_capacity=0", "buffer_capacity must be in [1,"),
        ("batch_size=0", "batch_size must be in [1,"),
        ("lr=nan", "lr must be a finite number"),
        ("gamma=nan", "gamma must be a finite number"),
        ("gamma=1.5", "gamma must be in [0, 1]"),
        ("tau=-1", "tau must be in (0, 1]"),
        ("hidden_layers=-1", "hidden_layers must be in [1,"),
        ("exploration_std=inf", "finite"),
    ],
)
def test_a_bad_set_is_refused_before_a_run_dir_exists(
    task_file, tmp_path, capsys, setting, fragment
):
    out = tmp_path / "run"
    assert train(task_file, out, 8, "--set", setting) == 2
    assert fragment in one_error_line(capsys)
    assert not out.exists()


@pytest.fixture(scope="module")
def trained(task_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("trained") / "run"
    assert train(task_file, out, 16) == 0
    return out


def edited_copy(trained: Path, tmp_path: Path, edit) -> Path:
    run = tmp_path / "edited"
    run.mkdir()
    for path in trained.rglob("*"):
        if path.is_file():
            target = run / path.relative_to(trained)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
    config = json.loads((run / "config.json").read_text())
    edit(config)
    (run / "config.json").write_text(json.dumps(config))
    return run


def set_profile(**changes):
    return lambda config: config["profile"].update(changes)


def set_level0_horizon(config):
    config["task"]["levels"][0]["horizon"] = 10


@pytest.mark.parametrize(
    "edit, fragment",
    [
        (set_profile(hidden_units="abc"), "hidden_units must be of type int"),
        (set_profile(batch_size=0), "batch_size must be in [1,"),
        (set_profile(lr=float("nan")), "lr must be a finite number"),
        (set_profile(no_such_field=1), "unknown profile field(s) no_such_field"),
        (lambda config: config.update(algo="foo"), "unknown algorithm 'foo'"),
        (lambda config: config.update(num_envs=0), "num_envs must be an integer >= 1"),
        (set_level0_horizon, "do not give its episode_steps (6)"),
    ],
)
def test_an_edited_config_is_refused_by_eval_and_resume_changing_nothing(
    trained, task_file, tmp_path, capsys, edit, fragment
):
    run = edited_copy(trained, tmp_path, edit)
    before = snapshot(run)
    capsys.readouterr()
    assert main(["eval", str(run), "--episodes", "8"]) == 2
    assert fragment in one_error_line(capsys)
    assert train(task_file, run, 24, "--resume") == 2
    line = one_error_line(capsys)
    assert line.startswith("error: cannot resume: ") and fragment in line, line
    assert snapshot(run) == before


def test_resume_refuses_a_set_with_the_value_the_run_has(trained, task_file, tmp_path, capsys):
    before = snapshot(trained)
    capsys.readouterr()
    code = train(task_file, trained, 24, "--resume", "--set", "reward.subgoal_bonus=1.0")
    assert code == 2
    line = one_error_line(capsys)
    assert "was trained with reward.subgoal_bonus=None (its config.json)" in line, line
    assert "--set reward.subgoal_bonus=None" not in line
    assert snapshot(trained) == before


def final_weights(run_dir: Path) -> dict:
    last = sorted((run_dir / "checkpoints").glob("ckpt_*.pt"))[-1]
    return torch.load(last, map_location="cpu", weights_only=True)["learner"]["model"]


@pytest.mark.parametrize("chunks", [(52, 96), (52, 54, 96), (50, 51, 96)])
def test_a_resume_to_any_total_equals_a_straight_run(task_file, tmp_path, chunks):
    straight = tmp_path / "straight"
    assert train(task_file, straight, chunks[-1], *LEARN_EARLY) == 0
    resumed = tmp_path / "resumed"
    assert train(task_file, resumed, chunks[0], *LEARN_EARLY) == 0
    for total in chunks[1:]:
        assert train(task_file, resumed, total, "--resume", *LEARN_EARLY) == 0
        assert [int(r["episode"]) for r in rows(resumed)] == list(range(1, total + 1))
    assert rows(resumed) == rows(straight)
    a, b = final_weights(resumed), final_weights(straight)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_checkpoint_inside_a_round_without_its_rows_is_refused(task_file, tmp_path, capsys):
    run = tmp_path / "run"
    assert train(task_file, run, 52, *LEARN_EARLY) == 0
    checkpoint = sorted((run / "checkpoints").glob("ckpt_*.pt"))[-1]
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    assert len(state.pop("pending_metrics")) == 4  # episodes 53-56 of the last round of 8
    torch.save(state, checkpoint)
    before = snapshot(run)
    capsys.readouterr()
    assert train(task_file, run, 96, "--resume", *LEARN_EARLY) == 2
    assert "ends inside a round of B = 8" in one_error_line(capsys)
    assert snapshot(run) == before
