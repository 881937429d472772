"""The benchmark suite (`mh_mujoco.suite`, `mh-mujoco suite`): its tasks, budgets and protocol."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from mh_mujoco.cli import main
from mh_mujoco.evaluate import EVAL_SEED, REPORT_RADII
from mh_mujoco.suite import FINGERPRINTS, SUITE, suite_task, task_fingerprint
from mh_mujoco.task import load_task, task_names

ROOT = Path(__file__).resolve().parents[1]


def test_suite_json_lists_the_eight_tasks_with_budgets_and_the_protocol(capsys):
    assert main(["suite", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    rows = {row["task"]: row for row in listing["tasks"]}
    assert list(rows) == [entry.task for entry in SUITE] and len(rows) == 8
    assert set(rows) <= set(task_names())
    arenas = {(row["arena"], row["kind"]) for row in rows.values()}
    assert arenas == {
        (arena, kind)
        for arena in ("low", "mid", "high", "warehouse")
        for kind in ("paper", "nearest")
    }
    for name, row in rows.items():
        spec = load_task(name)
        assert spec.arena == row["arena"]
        assert row["episodes"] * spec.episode_steps == row["frames"] == 600_000
    protocol = listing["protocol"]
    assert protocol["episodes"] == 200 and protocol["seed"] == EVAL_SEED == 100_000
    assert protocol["success_radii_m"] == list(REPORT_RADII) == [0.1, 0.2, 0.3]
    assert protocol["score"] == "success_rate_at_0.1m" and protocol["score"] in protocol["figures"]
    assert listing["version"] == 1


def test_suite_table_names_every_task(capsys):
    assert main(["suite"]) == 0
    out = capsys.readouterr().out
    assert all(entry.task in out for entry in SUITE)
    assert "200 episodes from seed 100000" in out


def test_each_suite_task_matches_its_fingerprint():
    """A changed suite task is a new suite version: its fingerprint must be renewed with it."""
    for entry in SUITE:
        assert task_fingerprint(entry.spec()) == FINGERPRINTS[entry.task], entry.task
    changed = load_task("spread_low").to_dict()
    changed["control_dt"] *= 2
    assert task_fingerprint(type(entry.spec()).from_dict(changed)) != FINGERPRINTS["spread_low"]


def test_the_warehouse_nearest_task_is_the_high_one_in_another_arena():
    warehouse = load_task("warehouse_nearest_path").to_dict()
    high = load_task("spread_high_nearest_path").to_dict()
    differ = {key for key in warehouse if warehouse[key] != high[key]}
    assert differ == {"name", "arena"} and warehouse["arena"] == "warehouse"


def test_an_unknown_suite_task_is_one_line_naming_the_suite():
    try:
        suite_task("spread_low_assigned")
    except Exception as exc:  # UserError
        assert "spread_low_nearest" in str(exc) and "\n" not in str(exc)
    else:
        raise AssertionError("spread_low_assigned is not a suite task")


def test_importing_the_suite_imports_neither_torch_nor_mujoco():
    code = "import sys, mh_mujoco.suite; print('torch' in sys.modules, 'mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.stdout.split() == ["False", "False"], out.stderr
