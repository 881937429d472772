"""`mh-mujoco train --set FIELD=VALUE`: one run's changes of the profile and of the task's
reward, used by the learner (its checkpoint's networks and replay rows, its episodes' length),
kept in config.json, refused with one line when they do not fit, checked on resume."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from mh_mujoco.learn.overrides import apply_overrides, parse_overrides
from mh_mujoco.learn.profiles import PROFILES
from mh_mujoco.learn.rundir import latest_checkpoint, load_checkpoint
from mh_mujoco.task import load_task


def train(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", "train", "spread_low_matched", "--algo", "maddpg",
         "--profile", "strong", "--no-progress", *args],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def one_line_error(result: subprocess.CompletedProcess, *fragments: str) -> None:
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert all(fragment in lines[0] for fragment in fragments), lines


def test_changes_reach_the_run_and_its_config(tmp_path):
    run = tmp_path / "run"
    result = train("--episodes", "64", "--out", str(run),
                   "--set", "twin_critics=False", "--set", "hidden_units=32",
                   "--set", "reward.credit=shared", "--set", "reward.goal_distance=geodesic")  # fmt: skip
    assert result.returncode == 0, result.stderr
    config = json.loads((run / "config.json").read_text())
    assert config["overrides"] == {
        "twin_critics": False,
        "hidden_units": 32,
        "reward.credit": "shared",
        "reward.goal_distance": "geodesic",
    }
    assert config["profile"]["twin_critics"] is False and config["profile"]["hidden_units"] == 32
    assert config["profile"]["policy_delay"] == PROFILES["strong"].policy_delay  # untouched
    assert config["task"]["reward"]["credit"] == "shared"
    assert config["task"]["reward"]["goal_distance"] == "geodesic"
    assert config["task"]["reward"]["goal_term"] == "matched"  # the task file's own
    # the learner trained with them, not only the config: its networks are 32 units wide
    # (the profile's 128) with no twin critic, and its replay rows were paid with shared
    # credit (every robot the same reward but for its own target bonus; per-robot: never)
    state = load_checkpoint(latest_checkpoint(run / "checkpoints"))
    model = state["learner"]["model"]
    assert PROFILES["strong"].hidden_units == 128 and PROFILES["strong"].twin_critics
    assert model["levels.0.actor.weights.0"].shape[1] == 32
    assert model["levels.0.critic.weights.1"].shape[1:] == (32, 32)
    assert not [key for key in model if "critic2" in key]
    rewards = state["buffers"][0]["reward"].numpy()  # (rows, N)
    assert len(rewards) == 64 * 40 and np.mean(np.ptp(rewards, axis=1) < 1e-6) > 0.5
    # resume: the same changes (or none) continue the run; a different one is refused and
    # leaves the run dir as it was
    before = (run / "metrics.csv").read_text()
    one_line_error(
        train("--episodes", "128", "--out", str(run), "--resume", "--set", "twin_critics=True"),
        "cannot resume",
        "was trained with",
        "twin_critics=False",
    )
    assert (run / "metrics.csv").read_text() == before
    result = train("--episodes", "128", "--out", str(run), "--resume", "--set", "hidden_units=32")
    assert result.returncode == 0, result.stderr
    assert len((run / "metrics.csv").read_text().splitlines()) == 1 + 128


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ("bogus=1", "Profile has no field 'bogus'; valid: hidden_layers"),
        ("name=x", "Profile has no field 'name'"),
        ("twin_critics=3", "twin_critics: expected True or False"),
        ("hidden_units=1.5", "hidden_units: expected a value of type int"),
        ("lr=fast", "lr: expected a value of type float"),
        ("action_head=softmax", "target_noise must be >= 0, and > 0 only with action_head 'tanh'"),
        ("reward.credit=nope", "unknown reward credit 'nope'; valid: shared, per_robot"),
        ("reward.zzz=1", "RewardSpec has no field 'zzz'; valid: robot_collision"),
        ("noequals", "--set takes FIELD=VALUE"),
        ("task.goal_order=sorted", "unknown goal_order 'sorted'; valid: fixed, matched, nearest"),
        ("task.levels=3", "cannot change TaskSpec field 'levels'"),
        ("task.name=x", "TaskSpec has no field 'name'"),
        ("task.levels.2.horizon=4", "field 'levels' needs an index 0..1 and a field after it"),
        ("task.levels.0=4", "field 'levels' needs an index 0..1 and a field after it"),
        ("task.levels.0.speed=4", "LevelSpec levels.0 has no field 'speed'; valid: sensitivity"),
        ("task.levels.0.horizon=0", "level horizon must be an integer >= 1, got 0"),
        ("task.levels.1.sensitivity=1.0", "sensitivities must not decrease upwards"),
        ("task.sensing.see_robots=3", "see_robots: expected True or False"),
        ("task.arena.size=3", "TaskSpec field 'arena' has no fields of its own"),
    ],
)
def test_bad_changes_are_refused_before_anything_is_written(tmp_path, change, fragment):
    one_line_error(
        train("--episodes", "64", "--out", str(tmp_path / "run"), "--set", change), fragment
    )
    assert not (tmp_path / "run").exists()


def test_values_are_parsed_to_the_fields_types():
    profile, task = apply_overrides(
        PROFILES["strong"],
        load_task("spread_low"),
        parse_overrides(
            ["lr=1", "grad_clip=None", "grad_clip=0.5", "reward.target_bonus=2",
             "task.goal_order=nearest", "task.success_radius=0.2"]
        ),
    )  # fmt: skip
    assert task.goal_order == "nearest" and task.success_radius == 0.2
    assert profile.lr == 1.0 and isinstance(profile.lr, float)
    assert profile.grad_clip == 0.5  # the last of repeated keys wins
    assert task.reward.target_bonus == 2.0 and isinstance(task.reward.target_bonus, float)
    profile, _ = apply_overrides(PROFILES["paper"], load_task("spread_low"), {"grad_clip": None})
    assert profile.grad_clip is None


def test_dotted_paths_change_a_part_of_the_task_and_nothing_else():
    task = load_task("spread_high_nearest_rays")
    _, changed = apply_overrides(
        PROFILES["strong"],
        task,
        parse_overrides(
            ["task.sensing.see_robots=True", "task.levels.0.horizon=10",
             "task.levels.1.horizon=4", "task.goal_order=matched"]
        ),
    )  # fmt: skip
    assert changed.sensing.see_robots is True
    assert changed.sensing.num_rays == task.sensing.num_rays == 8  # the rest of the part kept
    assert [level.horizon for level in changed.levels] == [10, 4]
    assert [level.sensitivity for level in changed.levels] == [5.0, 30.0]
    assert changed.episode_steps == 40 and changed.goal_order == "matched"
    assert task.sensing.see_robots is False and task.levels[0].horizon == 8  # the original kept


def test_resume_compares_a_dotted_change_with_the_stored_config(tmp_path):
    run = tmp_path / "run"
    result = train("--episodes", "64", "--out", str(run), "--set", "task.levels.0.horizon=10",
                   "--set", "task.levels.1.horizon=5")  # fmt: skip
    assert result.returncode == 0, result.stderr
    config = json.loads((run / "config.json").read_text())
    assert [level["horizon"] for level in config["task"]["levels"]] == [10, 5]
    assert config["episode_steps"] == 50
    # the episodes were 50 real steps long (the task file's: 8 x 5 = 40), as the run played
    # them: 64 episodes in one round of 64 envs
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert len(rows) == 64 and int(rows[-1]["env_steps"]) == 64 * 50
    one_line_error(
        train(
            "--episodes", "128", "--out", str(run), "--resume", "--set", "task.levels.0.horizon=8"
        ),
        "cannot resume",
        "was trained with",
        "task.levels.0.horizon=10",
    )
    result = train("--episodes", "128", "--out", str(run), "--resume",
                   "--set", "task.levels.0.horizon=10", "--set", "task.levels.1.horizon=5")  # fmt: skip
    assert result.returncode == 0, result.stderr
