"""`mh-mujoco export-policy`: weights-only run dirs (the bundled policies) and what they refuse."""

from __future__ import annotations

import hashlib
import json

import pytest
import torch

from mh_mujoco.cli import main

TASK_FILE = """
from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="export_tiny", arena="low", num_robots=2, num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=3), LevelSpec(sensitivity=30.0, horizon=2)),
)
"""


def tree_digest(root) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny MH-DDPG run dir with an eval.json, and its weights-only export."""
    root = tmp_path_factory.mktemp("export")
    task = root / "export_tiny.py"
    task.write_text(TASK_FILE)
    run = root / "run"
    argv = ["train", str(task), "--algo", "mhddpg", "--episodes", "8", "--num-envs", "4"]
    learn_early = ["--set", "learning_starts=8", "--set", "batch_size=8"]  # optimiser state too
    assert main([*argv, *learn_early, "--out", str(run), "--no-progress"]) == 0
    assert main(["eval", str(run), "--episodes", "8", "--seed", "5", "--json"]) == 0
    exported = root / "exported"
    assert main(["export-policy", str(run), "--out", str(exported)]) == 0
    return run, exported


def test_export_is_small_and_keeps_the_run_dir_layout(trained):
    run, exported = trained
    assert {p.name for p in exported.iterdir()} == {
        "config.json",
        "metrics.csv",
        "eval.json",
        "checkpoints",
    }
    for name in ("config.json", "metrics.csv", "eval.json"):
        assert (exported / name).read_bytes() == (run / name).read_bytes()
    (checkpoint,) = (exported / "checkpoints").iterdir()
    original = sorted((run / "checkpoints").iterdir())[-1]
    assert checkpoint.name == original.name
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    full = torch.load(original, map_location="cpu", weights_only=True)
    assert set(state) == {"format", "algo", "episodes", "wall_s", "exported", "learner"}
    assert set(state["learner"]) == {"model"} and {"buffers", "rng"} <= set(full)
    assert full["learner"]["optimizers"] and len(full["buffers"][0]["obs"]) > 0
    assert all(
        torch.equal(v, full["learner"]["model"][k]) for k, v in state["learner"]["model"].items()
    )
    assert checkpoint.stat().st_size < 0.7 * original.stat().st_size  # weights only
    assert not list(exported.parent.glob(".exported*"))  # no staging dir left behind


def test_exported_policy_acts_exactly_as_the_run(trained, capsys):
    run, exported = trained
    capsys.readouterr()
    results = []
    for target in (run, exported):
        assert main(["eval", str(target), "--episodes", "8", "--seed", "11", "--json"]) == 0
        results.append(json.loads(capsys.readouterr().out))
    for key in ("success_rate", "coverage", "return_mean", "worst_goal_distance_median_m"):
        assert results[0][key] == results[1][key]


def test_eval_of_an_export_leaves_its_eval_json(trained, capsys):
    _, exported = trained
    before = tree_digest(exported)
    assert main(["eval", str(exported), "--episodes", "4", "--seed", "99", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["seed"] == 99
    assert tree_digest(exported) == before


def test_export_refuses_and_resume_refuses(trained, tmp_path, capsys):
    run, exported = trained
    before = tree_digest(exported)
    assert main(["export-policy", str(run), "--out", str(exported)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["export-policy", str(tmp_path), "--out", str(tmp_path / "x")]) == 2
    assert "not a run dir" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    argv = ["train", str(run.parent / "export_tiny.py"), "--algo", "mhddpg", "--episodes", "16"]
    assert main([*argv, "--out", str(exported), "--resume", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: cannot resume") and "exported policy" in err
    assert len(err.splitlines()) == 1
    assert tree_digest(exported) == before


def test_export_keeps_the_evaluations_during_training(tmp_path):
    task = tmp_path / "export_tiny.py"
    task.write_text(TASK_FILE)
    run, exported = tmp_path / "run", tmp_path / "exported"
    argv = ["train", str(task), "--algo", "maddpg", "--episodes", "8", "--num-envs", "4"]
    argv += ["--eval-every", "4", "--eval-episodes", "4", "--out", str(run), "--no-progress"]
    assert main(argv) == 0
    assert main(["export-policy", str(run), "--out", str(exported)]) == 0
    rows = (run / "evals.csv").read_text().splitlines()
    assert len(rows) == 3  # the header, then episodes 4 and 8
    assert (exported / "evals.csv").read_text() == (run / "evals.csv").read_text()
