"""The task-length warning: a task whose episode is too short for its arena says so, once."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest

from mh_mujoco.cli import main, warn_task_length
from mh_mujoco.sim.reach import TRAVEL_FRACTION, task_length_warning
from mh_mujoco.task import LevelSpec, load_task, spread_task, task_names

GATES = Path(__file__).resolve().parent / "data" / "arenas" / "two_gates.xml"
COMMANDS = (("train", "task"), ("eval", "target"), ("rollout", "target"))
NUMBERS = re.compile(
    r"up to (?P<needed>[\d.]+) m .* reach (?P<longest>[\d.]+) m, but a robot covers about "
    r"(?P<covered>[\d.]+) m in its (?P<steps>\d+)-step episode .* at least (?P<suffices>\d+) steps"
)


def gates_task(horizon: int):
    """The paper's spread task in two_gates.xml with H_0 = horizon (T = 5 x horizon)."""
    levels = (LevelSpec(sensitivity=5.0, horizon=horizon), LevelSpec(sensitivity=30.0, horizon=5))
    return spread_task(name="gates", arena=str(GATES), levels=levels)


def write_task_file(tmp_path: Path, horizon: int) -> Path:
    path = tmp_path / "gates.py"
    path.write_text(
        "from mh_mujoco.task import LevelSpec, spread_task\n"
        f"TASK = spread_task(name='gates', arena={str(GATES)!r}, levels=(LevelSpec("
        f"sensitivity=5.0, horizon={horizon}), LevelSpec(sensitivity=30.0, horizon=5)))\n"
    )
    return path


@pytest.mark.parametrize("name", task_names())
def test_shipped_tasks_load_without_a_warning(name, capsys):
    assert task_length_warning(load_task(name)) is None
    for command, argument in COMMANDS:
        warn_task_length(argparse.Namespace(command=command, **{argument: name}))
    assert capsys.readouterr().err == ""


def test_the_papers_episode_is_too_short_for_two_gates():
    warning = task_length_warning(gates_task(8))  # T = 40, the paper's episode
    assert warning is not None and "\n" not in warning
    assert "'gates'" in warning and "two_gates.xml" in warning
    numbers = {key: float(value) for key, value in NUMBERS.search(warning).groupdict().items()}
    pace = TRAVEL_FRACTION * 2.0 * 0.1  # m per step: the fraction of 2 m/s, 0.1 s steps
    assert numbers["steps"] == 40 and numbers["covered"] == pytest.approx(40 * pace, abs=0.05)
    assert 5.5 < numbers["needed"] < numbers["longest"] < 8.0  # the reported 5.5-7 m of path
    assert numbers["suffices"] * pace >= numbers["longest"] - 0.05
    # what it asks for is enough, and so is the user's 80
    for horizon in (-(-int(numbers["suffices"]) // 5), 16):
        assert task_length_warning(gates_task(horizon)) is None, horizon


def test_every_task_command_warns_once_when_done(tmp_path, capsys):
    task_file = write_task_file(tmp_path, 8)
    run_dir = tmp_path / "run"  # a run dir is checked by the task of its config
    run_dir.mkdir()
    (run_dir / "config.json").write_text(json.dumps({"task": gates_task(8).to_dict()}))
    for command, argument in COMMANDS:
        for target in (task_file, run_dir):
            warn_task_length(argparse.Namespace(command=command, **{argument: str(target)}))
            err = capsys.readouterr().err
            assert err.startswith("warning: task 'gates' is too short") and err.count("\n") == 1
    warn_task_length(argparse.Namespace(command="plot", run_dirs=[str(run_dir)]))
    assert capsys.readouterr().err == ""


def test_cli_eval_prints_the_warning_after_its_figures(tmp_path, capsys):
    task_file = str(write_task_file(tmp_path, 8))
    assert main(["eval", task_file, "--policy", "heuristic", "--episodes", "2"]) == 0
    captured = capsys.readouterr()
    assert "success_rate" in captured.out
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: ") and "at least" in lines[0]
    # a refused command prints its one error line and nothing else
    assert main(["eval", task_file]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")


def test_the_docs_show_the_real_warning(monkeypatch):
    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)  # the arena's path is shown relative to the working directory
    warning = task_length_warning(gates_task(8))
    assert f"warning: {warning}\n" in (root / "docs" / "ARENAS.md").read_text()
