"""tools/reproduce.py: refuses bad cells with one line, and resumes without redoing cells."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "reproduce.py"


def reproduce(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT
    )


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--tasks", "spread_nowhere"], "unknown task 'spread_nowhere'"),
        (["--algos", "ppo"], "unknown algorithm 'ppo'"),
        (["--ablation", "spread_mid_anchor:ppo"], "unknown ablation algorithm"),
        (["--ablation", "nowhere:mhddpg"], "unknown ablation task 'nowhere'"),
        (["--ablation", "spread_low_matched:maddpg:twin"], "FIELD=VALUE pairs"),
        (["--ablation", "spread_low_matched:maddpg:bogus=1"], "Profile has no field 'bogus'"),
        (["--ablation", "spread_low_matched:maddpg:reward.credit=all"], "unknown reward credit"),
        (["--seeds", "0,x"], "--seeds must be comma-separated integers"),
        (["--episodes", "0"], "--episodes must be a positive integer"),
        (["--profile", "fast"], "unknown profile 'fast'; valid: paper, strong"),
        (["--update-every", "0"], "--update-every must be a positive integer"),
        (["--checkpoint-every", "0"], "--checkpoint-every must be a positive integer"),
    ],
)
def test_bad_cells_are_refused(args, expected, tmp_path):
    result = reproduce(*args, "--out", str(tmp_path / "runs"))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert expected in result.stderr
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_tiny_protocol_writes_results_and_resumes(tmp_path):
    args = [
        "--tasks",
        "spread_low",
        "--algos",
        "ddpg",
        "--seeds",
        "0",
        "--episodes",
        "8",
        "--num-envs",
        "4",
        "--eval-episodes",
        "4",
        "--ablation",
        "spread_mid_anchor:mhddpg",
        "--ablation-seeds",
        "0",
        "--out",
        str(tmp_path / "runs"),
        "--results",
        str(tmp_path / "results.json"),
        "--plots",
        str(tmp_path),
    ]
    first = reproduce(*args)
    assert first.returncode == 0, first.stderr
    assert first.stdout.count(" s\n") == 2  # two cells trained and evaluated
    results = json.loads((tmp_path / "results.json").read_text())
    cell = results["spread_low"]["ddpg"]
    assert cell["seeds"] == 1 and cell["episodes"] == 8
    assert 0.0 <= cell["success_mean"] <= 1.0 and cell["success_std"] == 0.0
    assert "success_rate_at_0.2m_mean" in cell
    assert results["ablations"]["spread_mid_anchor"]["mhddpg"]["seeds"] == 1
    assert (tmp_path / "curves_spread_low.png").is_file()
    assert (tmp_path / "curves_spread_mid_anchor.png").is_file()
    metrics = tmp_path / "runs" / "spread_low" / "ddpg" / "s0" / "metrics.csv"
    before = metrics.read_bytes()
    second = reproduce(*args)
    assert second.returncode == 0, second.stderr
    assert second.stdout.count(" s\n") == 0  # nothing redone
    assert metrics.read_bytes() == before
    assert json.loads((tmp_path / "results.json").read_text()) == results

    # cells brought from elsewhere, with no logs/ beside them, are summarised and plotted
    shutil.copytree(tmp_path / "runs", tmp_path / "moved", ignore=shutil.ignore_patterns("logs"))
    (tmp_path / "curves_spread_low.png").unlink()
    moved = reproduce(*[str(tmp_path / "moved") if a == str(tmp_path / "runs") else a for a in args])
    assert moved.returncode == 0, moved.stderr
    assert moved.stdout.count(" s\n") == 0 and (tmp_path / "curves_spread_low.png").is_file()

    # a cell killed before its first checkpoint (a config.json, nothing to resume) starts over
    run_dir = metrics.parent
    shutil.rmtree(run_dir / "checkpoints")
    (run_dir / "eval.json").unlink()
    third = reproduce(*args)
    assert third.returncode == 0, third.stderr
    assert third.stdout.count(" s\n") == 1
    log = (tmp_path / "runs" / "logs" / "spread_low_ddpg_s0.log").read_text()
    assert [
        line.startswith("$ mh-mujoco train") and "--resume" not in line
        for line in log.splitlines()
        if line.startswith("$ mh-mujoco train")
    ] == [True, True]
    again = json.loads((tmp_path / "results.json").read_text())
    for table in (again, results):
        del table["spread_low"]["ddpg"]["train_wall_s_mean"]
    assert again == results
