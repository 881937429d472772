"""`mh-mujoco train / eval RUN_DIR / plot` end to end through the CLI's main()."""

from __future__ import annotations

import json

import pytest

from mh_mujoco.cli import main

TASK_FILE = """
from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="cli_tiny", arena="low", num_robots=2, num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=3), LevelSpec(sensitivity=30.0, horizon=2)),
)
"""


@pytest.fixture()
def task_file(tmp_path):
    path = tmp_path / "cli_tiny.py"
    path.write_text(TASK_FILE)
    return path


def train_args(task_file, out, *extra, episodes=4):
    return [
        "train",
        str(task_file),
        "--algo",
        "mhddpg",
        "--episodes",
        str(episodes),
        "--num-envs",
        "2",
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]


def test_train_eval_plot(task_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(train_args(task_file, out)) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert main(train_args(task_file, out, "--resume", episodes=6)) == 0
    assert len((out / "metrics.csv").read_text().splitlines()) == 1 + 6
    capsys.readouterr()
    assert main(["eval", str(out), "--episodes", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["episodes"] == 3 and 0.0 <= result["success_rate"] <= 1.0
    png = tmp_path / "curves.png"
    assert main(["plot", str(out), str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--algo", "ppo"], "unknown algorithm"),
        (["--profile", "nope"], "unknown profile"),
        (["--episodes", "0"], "--episodes"),
        (["--num-envs", "-1"], "--num-envs"),
        (["--resume"], "not a run dir"),
    ],
)
def test_user_mistakes_exit_2_with_one_error_line(task_file, tmp_path, capsys, extra, message):
    assert main(train_args(task_file, tmp_path / "run", *extra)) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_existing_run_dir_is_refused_and_untouched(task_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(train_args(task_file, out)) == 0
    before = (out / "metrics.csv").read_bytes()
    assert main(train_args(task_file, out)) == 2
    assert "already exists" in capsys.readouterr().err
    assert (out / "metrics.csv").read_bytes() == before


def test_plot_and_eval_of_unknown_run_dir(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope"), "--out", str(tmp_path / "x.png")]) == 2
    assert "not a run dir" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_help_names_match_the_learners_and_the_parser_does_not_import_torch():
    import subprocess
    import sys

    from mh_mujoco.learn.commands import ALGORITHM_NAMES, PROFILE_NAMES
    from mh_mujoco.learn.maddpg import PROFILES
    from mh_mujoco.learn.mhddpg import ALGORITHMS

    assert ALGORITHM_NAMES == ALGORITHMS and PROFILE_NAMES == tuple(PROFILES)
    code = "import sys; from mh_mujoco.cli import build_parser; build_parser(); print('torch' in sys.modules)"
    assert (
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.strip()
        == "False"
    )
