"""The command line: exit codes, one-line errors, JSON output."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mh_mujoco.task import task_names


def mh(*args, check=True):
    result = subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", *args], capture_output=True, text=True, timeout=300
    )
    if check:
        assert result.returncode == 0, result.stderr
    return result


def assert_one_line_error(result, *fragments):
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


def test_tasks_json_lists_every_task():
    data = json.loads(mh("tasks", "--json").stdout)
    assert [row["name"] for row in data["tasks"]] == task_names()
    spread = {row["name"]: row for row in data["tasks"]}["spread_mid"]
    assert (
        spread["arena"],
        spread["robot"],
        spread["num_robots"],
        spread["num_goals"],
        spread["num_levels"],
    ) == ("mid", "point_mass", 3, 3, 2)


def test_unknown_task_lists_the_known_ones():
    assert_one_line_error(
        mh("eval", "nope", "--policy", "random", check=False), "nope", "spread_mid"
    )


@pytest.mark.parametrize(
    "args",
    [
        ["eval", "spread_low", "--policy", "bogus"],
        ["eval", "spread_low", "--policy", "random", "--episodes", "0"],
        ["eval", "spread_low"],
        ["frobnicate"],
    ],
)
def test_bad_flags_exit_2_with_one_line(args):
    assert_one_line_error(mh(*args, check=False))


def test_eval_heuristic_json(tmp_path):
    data = json.loads(
        mh("eval", "spread_low", "--policy", "heuristic", "--episodes", "8", "--json").stdout
    )
    for key in (
        "success_rate",
        "coverage",
        "return_mean",
        "collisions_mean",
        "obstacle_hits_mean",
        "episodes",
    ):
        assert key in data
    assert data["episodes"] == 8 and data["success_rate"] >= 0.75
    again = json.loads(
        mh("eval", "spread_low", "--policy", "heuristic", "--episodes", "8", "--json").stdout
    )
    assert again == data


def test_check_arena_ok_and_broken(tmp_path):
    assert "ok" in mh("check-arena", "assets/arenas/mid.xml").stdout
    broken = tmp_path / "broken.xml"
    broken.write_text(
        "<mujoco><worldbody><geom name='floor' type='plane' size='1 1 1'/></worldbody></mujoco>"
    )
    result = mh("check-arena", str(broken), "--json", check=False)
    assert result.returncode == 2
    report = json.loads(result.stdout)
    assert not report["ok"] and "bounds" in {issue["rule"] for issue in report["issues"]}


def test_bench_quick_json():
    data = json.loads(mh("bench", "--quick", "--json", "--num-envs", "8").stdout)
    for key in (
        "real_env_steps_per_s",
        "raw_physics_env_steps_per_s",
        "rays_env_steps_per_s",
        "mpe2_env_steps_per_s",
    ):
        assert data[key] > 0


def test_task_file_runs_headless_as_a_script(tmp_path):
    out = tmp_path / "run"
    result = subprocess.run(
        [
            sys.executable,
            "tasks/spread.py",
            "spread_low",
            "--episodes",
            "8",
            "--num-envs",
            "8",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    config = json.loads((out / "config.json").read_text())
    assert config["algo"] == "mhddpg" and config["task"]["name"] == "spread_low"
    rows = (out / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 8  # header + one row per episode


@pytest.mark.parametrize(
    "command",
    [
        ["eval", "spread_low", "--policy", "random"],
        ["rollout", "spread_low", "--policy", "random", "--out", "x.rollout.npz"],
    ],
)
def test_negative_seed_is_refused(command):
    assert_one_line_error(mh(*command, "--seed", "-1", check=False), "seed")


NONCONVEX = "tests/data/arenas/nonconvex_mesh.xml"


def test_check_arena_lines_are_those_of_the_docs():
    # `error: FILE: rule 'NAME': <element>: <message>`, one line per issue, as docs/ARENAS.md shows
    result = mh("check-arena", NONCONVEX, check=False)
    assert result.returncode == 2 and result.stdout == ""
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"error: {NONCONVEX}: rule 'mesh-convex': mesh 'ell' of geom ")
    assert line in (Path(__file__).resolve().parents[1] / "docs" / "ARENAS.md").read_text()


@pytest.mark.parametrize("command", [["eval"], ["rollout"], ["train"]])
def test_a_tasks_bad_arena_is_named_in_its_error_line(tmp_path, command):
    task = tmp_path / "bad_arena.py"
    arena = Path(NONCONVEX).resolve()
    task.write_text(
        f"from mh_mujoco.task import spread_task\nTASK = spread_task(name='bad', arena={str(arena)!r})\n"
    )
    extra = {
        "eval": ["--policy", "heuristic", "--episodes", "1"],
        "rollout": ["--policy", "heuristic", "--episodes", "1", "--out", str(tmp_path / "x.npz")],
        "train": ["--algo", "ddpg", "--episodes", "1", "--out", str(tmp_path / "run")],
    }[command[0]]
    result = mh(*command, str(task), *extra, check=False)
    assert_one_line_error(result, f"{NONCONVEX}: rule 'mesh-convex': mesh 'ell' of geom")


def test_help_of_every_command_prints():
    """argparse formats each help string with %: one unescaped % breaks `--help`."""
    from mh_mujoco.cli import build_parser

    parser = build_parser()
    parser.format_help()
    (commands,) = [a for a in parser._actions if a.choices and hasattr(a, "_name_parser_map")]
    for name, sub in commands.choices.items():
        assert sub.format_help(), name
    assert "make-arena" in mh("--help").stdout
