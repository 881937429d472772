"""tools/transfer_table.py (policies on arenas they never trained on) and its table
(`tools/results_tables.py --generalisation`): rows of several seeds, the stored commands are
the evaluations, the summary's means and worst arenas, refusals."""

from __future__ import annotations

import importlib.util
import json
import shlex
import sys
from pathlib import Path

import pytest

from mh_mujoco.cli import main

ROOT = Path(__file__).resolve().parents[1]
HIGH = "spread_high_nearest_path_mhddpg"
MID = "spread_mid_nearest_path_mhddpg"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look the module up by name
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("transfer") / "table.json"
    tool = load("transfer_table")
    argv = ["--policy", f"two={HIGH},{MID}", "--policy", HIGH, "--per-style", "0"]
    assert tool.main_tool([*argv, "--episodes", "4", "--out", str(out)]) == 0
    return json.loads(out.read_text()), out


def test_each_row_holds_its_seeds_evaluations_and_their_mean(table, capsys):
    results, _ = table
    assert list(results["policies"]) == ["two", HIGH]
    assert results["policies"]["two"]["seeds"] == 2
    assert [a["arena"] for a in results["arenas"]] == ["low", "mid", "high", "warehouse"]
    mid = results["arenas"][1]["rows"]["two"]
    assert len(mid["per_seed"]) == 2
    for key in ("success_rate", "coverage", "collisions_mean"):
        assert mid["mean"][key] == pytest.approx(sum(s[key] for s in mid["per_seed"]) / 2)
    # the stored command is the evaluation: run again, it gives the stored figures
    words = shlex.split(mid["per_seed"][1]["command"])
    assert words[:2] == ["mh-mujoco", "eval"] and MID in words[2] and "--arena" in words
    capsys.readouterr()
    assert main(words[1:]) == 0
    again = json.loads(capsys.readouterr().out)
    stored = mid["per_seed"][1]
    assert {key: again[key] for key in stored if key != "command"} == {
        key: value for key, value in stored.items() if key != "command"
    }
    heuristic = results["arenas"][0]["rows"]["heuristic"]["per_seed"][0]
    assert "--policy heuristic" in heuristic["command"]
    assert results["summary"]["two"]["shipped"]["mid"] == mid["mean"]["success_rate"]
    training = results["policies"][HIGH]["training"][0]
    assert training["trained_episodes"] == 15_000 and training["train_wall_s"] > 0


def test_the_generalisation_table_renders_every_row_and_arena(table):
    results, out = table
    lines = load("results_tables").generalisation_table(results)
    assert lines[0] == f"| arena | `two` (2 seeds) | `{HIGH}` (1 seed) | scripted heuristic |"
    low = next(line for line in lines if line.startswith("| low |"))
    rates = [s["success_rate"] for s in results["arenas"][0]["rows"]["two"]["per_seed"]]
    assert low.split(" | ")[1].startswith(f"{100 * sum(rates) / 2:.1f} %")
    assert sum(line.startswith("| warehouse |") for line in lines) == 2  # both tables


def test_the_summary_takes_the_mean_and_the_worst_generated_arena():
    tool = load("transfer_table")

    def arena(name, style, rate):
        return {"arena": name, "style": style, "rows": {"p": {"mean": {"success_rate": rate}}}}

    arenas = [arena("low", "shipped", 0.5), arena("d1", "doors", 0.9), arena("d2", "doors", 0.7)]
    arenas.append(arena("p1", "pillars", 0.8))
    summary = tool.summarise_rows(["p"], arenas)["p"]
    assert summary["shipped"] == {"low": 0.5}
    assert summary["doors"]["success_rate_mean"] == pytest.approx(0.8)
    assert (summary["doors"]["success_rate_worst"], summary["doors"]["worst_arena"]) == (0.7, "d2")
    assert summary["all_generated"]["success_rate_mean"] == pytest.approx(0.8)
    assert summary["all_generated"]["arenas"] == 3 and "aisles" not in summary


def test_an_existing_out_file_or_a_bad_policy_is_refused(table, capsys):
    _, out = table
    before = out.read_bytes()
    tool = load("transfer_table")
    assert tool.main_tool(["--policy", HIGH, "--per-style", "0", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_bytes() == before
    with pytest.raises(SystemExit) as exit_info:
        tool.main_tool(["--policy", "x=no_such_policy", "--out", str(out.with_name("n.json"))])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_policy" in err[0] and "[LABEL=]POLICY" in err[0]
    assert not out.with_name("n.json").exists()


def test_the_stored_commands_of_the_bundled_policies_tables_run_dry(capsys, monkeypatch):
    """Each results file of this tool whose policies ship in assets/checkpoints/ stores a
    command that parses and plans its evaluations (a file of run dirs needs those runs)."""
    monkeypatch.chdir(ROOT)
    tool = load("transfer_table")
    checked = 0
    for path in sorted((ROOT / "docs" / "results").glob("*.json")):
        command = json.loads(path.read_text()).get("command", "")
        if not command.startswith("python tools/transfer_table.py"):
            continue
        words = shlex.split(command)[2:]
        values = [words[i + 1] for i, word in enumerate(words) if word == "--policy"]
        dirs = [d for v in values for d in v.partition("=")[2 if "=" in v else 0].split(",")]
        if not all(tool.policy_dir(d).is_dir() for d in dirs):
            continue
        assert tool.main_tool([*words, "--dry-run"]) == 0, path.name
        planned = capsys.readouterr().out.splitlines()
        assert sum(line.startswith("mh-mujoco eval ") for line in planned) >= 8
        checked += 1
    assert checked >= 1


def test_side_by_side_evaluations_give_the_same_table(table, tmp_path):
    results, _ = table
    out = tmp_path / "jobs.json"
    argv = ["--policy", f"two={HIGH},{MID}", "--policy", HIGH, "--per-style", "0", "--jobs", "2"]
    assert load("transfer_table").main_tool([*argv, "--episodes", "4", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["arenas"] == results["arenas"]
