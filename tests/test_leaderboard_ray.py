"""tools/leaderboard.py run --ray: a tiny leaderboard sweep (one learner, two seeds, 8 training
episodes, 4 evaluation episodes, beside a scripted reference) as tasks on a local Ray that the
command starts, its cells landing in the leaderboard file and on its page."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from conftest import require_extra

require_extra("ray", "pip install 'mh_mujoco[ray]'")

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "leaderboard.py"
EPISODES, STEPS = 8, 40  # spread_low: episodes of 40 real steps


def leaderboard(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(TOOL), *args], capture_output=True, text=True, cwd=ROOT, timeout=300
    )


def test_a_tiny_leaderboard_sweep_runs_on_local_ray_into_the_json(tmp_path):
    board, runs = tmp_path / "leaderboard.json", tmp_path / "runs"
    cells = ["--tasks", "spread_low", "--algos", "ddpg,heuristic", "--seeds", "0,1"]
    budget = ["--frames", str(EPISODES * STEPS), "--eval-episodes", "4", "--num-envs", "4"]
    result = leaderboard("run", "--ray", *cells, *budget, "--out", str(runs), "--json", str(board))
    assert result.returncode == 0, result.stderr
    assert "2 cells on local Ray, 2 at a time" in result.stdout  # the learner's seeds, on Ray
    assert "progress: 2/2 cells done" in result.stdout

    data = json.loads(board.read_text())
    assert set(data["spread_low"]) == {"ddpg", "heuristic"}
    cell = data["spread_low"]["ddpg"]
    assert cell["source"] == "train" and cell["seeds"] == 2 and cell["frames"] == EPISODES * STEPS
    assert cell["eval_episodes"] == 4 and "--ray" in cell["command"]
    assert all(len(values) == 2 for values in cell["per_seed"].values())
    commands = cell["config"]["train_commands"]
    assert len(commands) == 2 and all(f"--episodes {EPISODES} --num-envs 4" in c for c in commands)
    for seed, command in enumerate(commands):
        run_dir = runs / "ddpg" / "spread_low" / "ddpg" / f"s{seed}"
        assert f"--out {run_dir}" in command
        evaluation = json.loads((run_dir / "eval.json").read_text())
        assert evaluation["trained_episodes"] == EPISODES and evaluation["episodes"] == 4
        assert cell["per_seed"]["coverage"][seed] == evaluation["coverage"]
    assert cell["train_wall_s_mean"] > 0
    assert data["spread_low"]["heuristic"]["source"] == "reference"

    page = tmp_path / "LEADERBOARD.md"
    figure = tmp_path / "profile.png"
    rendered = leaderboard(
        "render", "--json", str(board), "--out", str(page), "--figure", str(figure)
    )
    assert rendered.returncode == 0, rendered.stderr
    total = cell["train_wall_s_mean"] * cell["seeds"]
    assert f"Training wall time in total: {total:,.0f} s" in page.read_text()
    assert "| ddpg * | train | 2 | 320 |" in page.read_text()  # off the suite's budget: marked
