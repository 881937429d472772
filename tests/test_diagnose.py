"""tools/diagnose_hierarchy.py: the failure modes it names, and its output on a bundled run."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("diagnose", ROOT / "tools" / "diagnose_hierarchy.py")
diagnose = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(diagnose)


def layout(robots: list[tuple[float, float]], goals: list[tuple[float, float]]) -> np.ndarray:
    """(1, N, M) robot-goal distances of one episode's last step."""
    r, g = np.array(robots)[:, None, :], np.array(goals)[None, :, :]
    return np.linalg.norm(r - g, axis=-1)[None]


GOALS = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]


@pytest.mark.parametrize(
    "robots, mode",
    [
        ([(0.05, 0.0), (1.0, 0.05), (0.0, 0.95)], "success"),
        ([(0.2, 0.0), (1.0, 0.05), (0.0, 0.95)], "imprecise"),  # 0.2 m from its goal
        ([(0.05, 0.0), (-0.05, 0.0), (1.0, 0.0)], "doubled"),  # two on goal 0, goal 2 bare
        ([(0.05, 0.0), (0.5, 0.5), (1.0, 0.0)], "stranded"),  # one between goals, none doubled
    ],
)
def test_each_layout_falls_in_its_mode(robots, mode):
    modes = diagnose.failure_modes(layout(robots, GOALS), radius=0.1, near=0.3)
    assert modes == {k: float(k == mode) for k in ("success", "imprecise", "doubled", "stranded")}


def test_the_modes_are_fractions_of_all_episodes():
    episodes = np.concatenate(
        [
            layout([(0.05, 0.0), (1.0, 0.05), (0.0, 0.95)], GOALS),
            layout([(0.05, 0.0), (-0.05, 0.0), (1.0, 0.0)], GOALS),
            layout([(0.05, 0.0), (-0.05, 0.0), (1.0, 0.0)], GOALS),
            layout([(0.2, 0.0), (1.0, 0.05), (0.0, 0.95)], GOALS),
        ]
    )
    modes = diagnose.failure_modes(episodes, radius=0.1, near=0.3)
    assert modes == {"success": 0.25, "imprecise": 0.25, "doubled": 0.5, "stranded": 0.0}


def test_the_matching_decides_imprecise_not_the_nearest_robot():
    # robot 0 is within 0.3 m of goals 0 and 1 and robot 1 of goal 2, but one goal must be
    # matched to robot 2, far away: not imprecision, though each goal's nearest robot is near
    robots = [(0.5, 0.05), (0.0, 0.0), (2.0, 2.0)]
    goals = [(0.4, 0.0), (0.6, 0.0), (0.0, 0.05)]
    modes = diagnose.failure_modes(layout(robots, goals), radius=0.1, near=0.3)
    assert modes["imprecise"] == 0.0 and modes["success"] == 0.0


def test_the_tool_reports_plan_and_real_failures_of_a_bundled_run():
    run_dir = ROOT / "assets" / "checkpoints" / "spread_low_matched_mhddpg"
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "tools" / "diagnose_hierarchy.py"),
            str(run_dir),
            "--episodes",
            "16",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    result = json.loads(out.stdout)
    for key in ("real_failures", "plan_failures"):
        assert sum(result[key].values()) == pytest.approx(1.0)
    assert result["real_failures"]["success"] == result["real_worst_goal"]["within_radius"]
    last = result["tracking_last_segment"]
    assert last["settled"]["share"] + last["moved"]["share"] == pytest.approx(1.0)
    for part in last.values():
        if part["share"]:
            assert 0.0 <= part["within_radius"] <= 1.0
        if part["missed_touching_a_robot"] is not None:
            assert 0.0 <= part["missed_touching_a_robot"] <= 1.0 and part["within_radius"] < 1.0
