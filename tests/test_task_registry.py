"""The task registry: tasks/ holds families, and every task keeps its name and its spec."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import mh_mujoco.task as task_module
from mh_mujoco.cli import main
from mh_mujoco.task import (
    LevelSpec,
    RangeSensing,
    RewardSpec,
    TaskError,
    TaskSpec,
    load_task,
    registered_tasks,
    task_names,
)

ROOT = Path(__file__).resolve().parents[1]
NAMES = {
    "spread_low", "spread_mid", "spread_high",
    "spread_low_diffdrive", "spread_mid_diffdrive", "spread_high_diffdrive",
    "spread_low_matched", "spread_mid_matched", "spread_high_matched",
    "spread_low_matched_reward", "spread_low_assigned", "spread_low_nearest",
    "spread_mid_matched_rays", "spread_high_matched_rays",
    "spread_mid_matched_sensing", "spread_high_matched_sensing",
    "spread_mid_matched_slide", "spread_high_matched_slide",
    "spread_mid_sensing", "spread_high_sensing",
    "spread_mid_nearest_rays", "spread_high_nearest_rays",
    "spread_mid_nearest_path", "spread_high_nearest_path", "spread_high_nearest_path_arenas",
    "spread_mid_anchor",
    "warehouse", "warehouse_sensing", "warehouse_nearest_path",
}  # fmt: skip
"""The names the bundled policies, the results files and the docs use."""
PAPER = (LevelSpec(sensitivity=5.0, horizon=8), LevelSpec(sensitivity=30.0, horizon=5))
FAMILY_FILE = """
from mh_mujoco.task import TaskFamily, Variant
FAMILY = TaskFamily(prefix="mine", arenas={"low": "open", "mid": "some obstacles"}, variants=(
    Variant(suffix="", arenas=("low", "mid"), description="base"),
    Variant(suffix="slow", arenas=("mid",), options={"control_dt": 0.2}, description="Slow."),
))
"""
ONE_TASK_FILE = """\"\"\"A user's task: four robots.\"\"\"
from mh_mujoco.task import spread_task
TASK = spread_task(name="four", arena="low", num_robots=4, num_goals=4)
"""


def test_the_registry_lists_every_task_name_and_two_family_files(capsys):
    assert set(task_names()) == NAMES and task_names() == sorted(NAMES)
    assert main(["tasks", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["tasks"]
    assert [row["name"] for row in rows] == sorted(NAMES)
    files = {row["name"]: row["file"] for row in rows}
    assert {name for name, file in files.items() if file == "tasks/warehouse.py"} == {
        "warehouse",
        "warehouse_sensing",
        "warehouse_nearest_path",
    }
    assert set(files.values()) == {"tasks/spread.py", "tasks/warehouse.py"}
    assert sorted(p.name for p in (ROOT / "tasks").iterdir() if p.suffix == ".py") == [
        "spread.py",
        "warehouse.py",
    ]


def test_a_representative_task_keeps_every_field():
    """The whole spec of spread_high_nearest_path, as its own file gave it before the families."""
    expected = {
        "name": "spread_high_nearest_path",
        "arena": "high",
        "robot": "point_mass",
        "num_robots": 3,
        "num_goals": 3,
        "levels": [{"sensitivity": 5.0, "horizon": 8}, {"sensitivity": 30.0, "horizon": 5}],
        "reward": {
            "robot_collision": -1.0,
            "obstacle_hit": -10.0,
            "goal_weight": 1.0,
            "goal_term": "matched",
            "credit": "per_robot",
            "target_bonus": 1.0,
            "subgoal_bonus": None,
            "subgoal_team_share": 0.0,
            "goal_distance": "euclidean",
            "subgoal_distance": "geodesic",
        },
        "success_radius": 0.1,
        "control_dt": 0.1,
        "physics_substeps": 5,
        "anchor": False,
        "min_goal_separation": 0.3,
        "goal_order": "nearest",
        "sensing": {"num_rays": 8, "max_range": 1.0, "see_robots": False, "levels": [0]},
        "abstract_moves": "free",
        "goal_view": "straight",
        "subgoal_view": "path",
        "heading_view": False,
        "training_arenas": [],
        "arena_curriculum_rounds": 0,
    }
    assert json.loads(json.dumps(load_task("spread_high_nearest_path").to_dict())) == expected


@pytest.mark.parametrize(
    "expected",
    [
        TaskSpec(name="spread_low", arena="low", levels=PAPER),
        TaskSpec(name="spread_mid_diffdrive", arena="mid", robot="diff_drive", levels=PAPER),
        TaskSpec(name="spread_mid_anchor", arena="mid", levels=PAPER, anchor=True),
        TaskSpec(
            name="spread_low_assigned",
            arena="low",
            levels=PAPER,
            reward=RewardSpec(goal_term="assigned"),
        ),
        TaskSpec(
            name="spread_low_matched_reward",
            arena="low",
            levels=PAPER,
            reward=RewardSpec(goal_term="matched", credit="per_robot"),
        ),
        TaskSpec(
            name="spread_high_matched_sensing",
            arena="high",
            levels=PAPER,
            reward=RewardSpec(goal_term="matched", credit="per_robot"),
            goal_order="matched",
            sensing=RangeSensing(num_rays=8, max_range=1.0, levels=(0, 1)),
            abstract_moves="slide",
        ),
        TaskSpec(
            name="spread_mid_nearest_rays",
            arena="mid",
            levels=PAPER,
            reward=RewardSpec(goal_term="matched", credit="per_robot", target_bonus=1.0),
            goal_order="nearest",
            sensing=RangeSensing(num_rays=8, max_range=1.0, levels=(0,)),
        ),
        TaskSpec(
            name="warehouse_sensing",
            arena="warehouse",
            levels=PAPER,
            sensing=RangeSensing(num_rays=8, max_range=1.0, levels=(0, 1)),
            abstract_moves="slide",
        ),
    ],
    ids=lambda task: task.name,
)
def test_representative_tasks_equal_their_literal_specs(expected):
    assert load_task(expected.name) == expected
    assert load_task(expected.name).to_dict() == expected.to_dict()


def test_a_family_file_takes_a_task_name_after_a_colon(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    for name, registered in registered_tasks().items():
        assert load_task(f"{registered.file}:{name}") == load_task(name)
        assert registered.description.strip(), name
    with pytest.raises(
        TaskError, match=r"defines a family .*tasks/spread.py:NAME.*spread_mid_anchor"
    ):
        load_task("tasks/spread.py")
    with pytest.raises(TaskError, match=r"has no task 'warehouse_dark'; its tasks: warehouse, "):
        load_task("tasks/warehouse.py:warehouse_dark")
    assert main(["eval", "tasks/spread.py", "--policy", "heuristic", "--episodes", "1"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: task file tasks/spread.py defines a")


def test_a_users_task_files_load_by_path(tmp_path):
    one, family = tmp_path / "four.py", tmp_path / "mine.py"
    one.write_text(ONE_TASK_FILE)
    family.write_text(FAMILY_FILE)
    assert load_task(str(one)) == TaskSpec(
        name="four", arena="low", num_robots=4, num_goals=4, levels=PAPER
    )
    with pytest.raises(TaskError, match="defines one TASK"):
        load_task(f"{one}:four")
    assert load_task(f"{family}:mine_mid_slow") == TaskSpec(
        name="mine_mid_slow", arena="mid", levels=PAPER, control_dt=0.2
    )
    with pytest.raises(TaskError, match="its tasks: mine_low, mine_mid, mine_mid_slow$"):
        load_task(f"{family}:mine_high")


def test_the_registry_reads_every_file_and_refuses_a_name_defined_twice(tmp_path, monkeypatch):
    monkeypatch.setattr(task_module, "TASKS_DIR", tmp_path)
    (tmp_path / "four.py").write_text(ONE_TASK_FILE)
    (tmp_path / "mine.py").write_text(FAMILY_FILE)
    (tmp_path / "_helpers.py").write_text("raise RuntimeError('skipped')\n")
    tasks = registered_tasks()
    assert list(tasks) == ["four", "mine_low", "mine_mid", "mine_mid_slow"]
    assert tasks["four"].description == "A user's task: four robots."
    assert tasks["mine_mid_slow"].description == "Slow." and load_task("mine_low").arena == "low"
    (tmp_path / "other.py").write_text(FAMILY_FILE)
    with pytest.raises(TaskError, match=r"'mine_low' is defined by both .*mine.py and .*other.py"):
        task_names()


def test_a_variant_in_an_arena_its_family_lacks_is_refused(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(FAMILY_FILE.replace('arenas=("mid",)', 'arenas=("high",)'))
    with pytest.raises(TaskError, match=r"variant 'slow' lists arenas \['high'\].*low, mid"):
        load_task(f"{bad}:mine_low")


def test_the_family_script_lists_its_tasks_and_asks_for_one():
    listed = subprocess.run(
        [sys.executable, "tasks/spread.py"], cwd=ROOT, capture_output=True, text=True
    )
    assert listed.returncode == 0, listed.stderr
    spread = {name for name in NAMES if name.startswith("spread_")}
    shown = {word.strip(",") for line in listed.stdout.splitlines() for word in line.split()}
    assert spread <= shown and "warehouse" not in shown
    assert "Ablation: the paper's task in anchor mode (HAC-style)." in listed.stdout
    unnamed = subprocess.run(
        [sys.executable, "tasks/warehouse.py", "--episodes", "8"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert unnamed.returncode == 2 and unnamed.stdout == ""
    assert unnamed.stderr.splitlines() == [
        "error: name the task first: python tasks/warehouse.py NAME [flags]; its tasks: "
        "warehouse, warehouse_sensing, warehouse_nearest_path"
    ]
