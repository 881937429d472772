"""tools/leaderboard.py collect: a results file's cell enters the leaderboard only when it is the
leaderboard's own configuration, task, budget and evaluation, with its provenance; the page
states the training cost."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from leaderboard_tool import exit_code, load_tool, one_error_line

from mh_mujoco.suite import FIGURES, SCORE, suite_task

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
CANDIDATES = [
    ("top_levers_15k.json", "spread_low_nearest", "mhddpg"),
    ("path_mid_15k.json", "spread_mid_nearest_path", "mhddpg"),
    ("nearest_bonus_15k.json", "spread_low_nearest", "maddpg"),
]
MHDDPG = "mhddpg:upper_noise_scale=0.1667,hindsight_goals=final"


def source_cell(results: dict, task: str, algo: str) -> dict:
    if algo in results.get(task, {}):
        return results[task][algo]
    (cell,) = [c for v, c in results["ablations"][task].items() if v.split(":")[0] == algo]
    return cell


@pytest.fixture()
def board(tmp_path) -> Path:
    """A copy of the committed leaderboard with its scripted references alone (the cells that
    trained, collected or not, left out)."""
    data = json.loads((RESULTS / "leaderboard.json").read_text())
    for key, cells in data.items():
        if key not in ("suite", "protocol"):
            for algo in [a for a, c in cells.items() if c["source"] != "reference"]:
                del cells[algo]
    path = tmp_path / "leaderboard.json"
    path.write_text(json.dumps(data))
    return path


def test_matching_results_cells_are_collected_with_their_provenance(board, capsys):
    tool = load_tool()
    for name, task, algo in CANDIDATES:
        argv = ["collect", "--results", str(RESULTS / name), "--task", task, "--algo", algo]
        assert tool.main([*argv, "--json", str(board)]) == 0
    data = json.loads(board.read_text())
    for name, task, algo in CANDIDATES:
        results = json.loads((RESULTS / name).read_text())
        protocol, theirs = results["protocol"], source_cell(results, task, algo)
        cell = data[task][algo]
        assert cell["source"] == "collected" and cell["seeds"] == len(theirs["success_per_seed"])
        assert cell["frames"] == suite_task(task).frames == protocol["episodes"] * 40
        assert cell["eval_episodes"] == protocol["eval_episodes"] == 200
        assert cell["per_seed"] == {
            SCORE: theirs["success_per_seed"],
            "coverage": theirs["coverage_per_seed"],
        }
        assert cell["mean"][SCORE] == theirs["success_rate_at_0.1m_mean"]
        assert set(cell["mean"]) == set(FIGURES)
        assert cell["train_wall_s_mean"] == theirs["train_wall_s_mean"]
        assert cell["config"] == {**tool.learner_config(algo), "num_envs": 64}
        origin = cell["collected_from"]
        assert origin["file"] == f"docs/results/{name}" and origin["command"] == protocol["command"]
        assert origin["collected"] is True and origin["collected_how"] == protocol["collected_how"]
        assert origin["training_commands"] == protocol["commands"]
        assert origin["checked_commands"] == protocol["commands"]  # each one trains this method
    assert data["spread_low_nearest"]["mhddpg"]["collected_from"]["variant"] == MHDDPG
    # the file's random reference saw one contact more in 200 episodes than the leaderboard's
    differs = data["spread_low_nearest"]["mhddpg"]["collected_from"]["references_differ"]
    assert set(differs) <= {"heuristic", "random"}

    before = board.read_bytes()
    capsys.readouterr()
    name, task, algo = CANDIDATES[0]
    argv = ["collect", "--results", str(RESULTS / name), "--task", task, "--algo", algo]
    assert exit_code(tool.main, [*argv, "--json", str(board)]) == 2
    assert "--replace" in one_error_line(capsys) and board.read_bytes() == before
    assert tool.main([*argv, "--json", str(board), "--replace"]) == 0


def changed(edit):
    """top_levers_15k.json with `edit(results, protocol, cell)` applied."""
    results = json.loads((RESULTS / "top_levers_15k.json").read_text())
    edit(results, results["protocol"], results["ablations"]["spread_low_nearest"][MHDDPG])
    return results


def renamed(variant: str):
    def edit(results, protocol, cell):
        cells = results["ablations"]["spread_low_nearest"]
        cells[variant] = cells.pop(MHDDPG)

    return edit


def fewer_episodes(results, protocol, cell):
    protocol["episodes"] = cell["episodes"] = 10_000
    protocol["commands"] = protocol["commands"][:1]


MISMATCHES = [
    (lambda r, p, c: p.update(profile="paper"), "profile paper, the leaderboard's strong"),
    (lambda r, p, c: p.update(update_every=8), "--update-every 8, the leaderboard's 16"),
    (
        renamed("mhddpg:upper_noise_scale=0.1667"),
        "--set changes upper_noise_scale=0.1667, the leaderboard's "
        "upper_noise_scale=0.1667,hindsight_goals=final",
    ),
    (
        renamed(f"{MHDDPG},reward.subgoal_bonus=3.0"),
        "changes reward.subgoal_bonus=3.0 is not spread_low_nearest field for field",
    ),
    (fewer_episodes, "400,000 frames; the suite's budget of spread_low_nearest is 600,000"),
    (lambda r, p, c: p.update(num_envs=32), "B (num_envs) 32, the leaderboard's 64"),
    (lambda r, p, c: p.update(eval_episodes=100), "evaluated on 100 episodes from seed 100000"),
    (lambda r, p, c: p.update(eval_seed=0), "the suite's are 200 from 100000"),
    (lambda r, p, c: p.update(ablation_seeds=[0, 1]), "its protocol names 2 seeds"),
    (lambda r, p, c: c.pop("coverage_per_seed"), "lacks coverage_per_seed"),
    (
        lambda r, p, c: p["commands"].append(
            p["commands"][-1].replace("--profile strong", "--profile paper")
        ),
        "profile paper, the leaderboard's strong",
    ),
    (
        lambda r, p, c: p["commands"].append(
            p["commands"][-1].replace("spread_low_nearest", "spread_low")
        ),
        "task spread_low with changes none is not spread_low_nearest",
    ),
    (lambda r, p, c: p["commands"].pop(), "trains to 10000 episodes, its protocol says 15000"),
]


@pytest.mark.parametrize(("edit", "says"), MISMATCHES)
def test_a_mismatch_is_refused_with_one_line_naming_it(edit, says, tmp_path, capsys):
    source = tmp_path / "results.json"
    source.write_text(json.dumps(changed(edit)))
    out = tmp_path / "leaderboard.json"
    argv = ["collect", "--results", str(source), "--task", "spread_low_nearest"]
    assert exit_code(load_tool().main, [*argv, "--algo", "mhddpg", "--json", str(out)]) == 2
    assert says in one_error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--algo", "maddpg"], "holds no maddpg cell on spread_low_nearest"),
        (["--algo", "heuristic"], "collect takes a learner's cell, one of ddpg, maddpg, mhddpg"),
        (["--algo", "mhddpg", "--task", "spread_low_assigned"], "not a suite task"),
        (["--algo", "mhddpg", "--results", "nowhere.json"], "not a readable results file"),
        (["--algo", "mhddpg", "--results", "docs/results/fuzz_files.json"], "no protocol"),
    ],
)
def test_bad_collect_input_is_one_line(argv, says, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "leaderboard.json"
    given = {"--results": str(RESULTS / "top_levers_15k.json"), "--task": "spread_low_nearest"}
    for flag, value in zip(argv[::2], argv[1::2], strict=True):
        given[flag] = value
    flags = [item for pair in given.items() for item in pair]
    assert exit_code(load_tool().main, ["collect", *flags, "--json", str(out)]) == 2
    assert says in one_error_line(capsys)
    assert not out.exists()


def test_the_page_states_each_cells_training_cost_and_the_total(board, tmp_path):
    tool = load_tool()
    name, task, algo = CANDIDATES[0]
    argv = ["collect", "--results", str(RESULTS / name), "--task", task, "--algo", algo]
    assert tool.main([*argv, "--json", str(board)]) == 0
    data = json.loads(board.read_text())
    unknown = json.loads(json.dumps(data[task][algo]))
    unknown.update(source="score", train_wall_s_mean=None)
    unknown.pop("collected_from")
    data[task]["external/timeless"] = unknown
    board.write_text(json.dumps(data))
    out = tmp_path / "page.md"
    argv = ["render", "--json", str(board), "--out", str(out)]
    assert tool.main([*argv, "--figure", str(tmp_path / "profile.png")]) == 0
    page = out.read_text()
    seconds, seeds = data[task][algo]["train_wall_s_mean"], data[task][algo]["seeds"]
    assert f"Training wall time in total: {seconds * seeds:,.0f} s" in page
    assert f"over {seeds} runs in 1 cells" in page
    assert (
        f"| `{task}` | {algo} | collected | {seeds} | {seconds:,.0f} | {seconds * seeds:,.0f} |"
        in (page)
    )
    assert (
        f"Unknown (the cell records no training time): {task} / external/timeless (score)" in page
    )
    assert f"- {algo}: `{MHDDPG}` of docs/results/{name} (ablations, seeds 0, 1, 2)" in page


def test_a_sweeps_trained_by_commands_are_the_ones_checked(tmp_path, capsys):
    """A file written by a sweep stores each run dir's commands (protocol.trained_by): those are
    checked, per seed, instead of its written commands."""
    results = changed(lambda r, p, c: None)
    protocol = results["protocol"]
    straight = protocol["commands"][0].split("#")[0].replace("10000", "15000")
    protocol["trained_by"] = {
        f"spread_low_nearest/{MHDDPG.replace(':', '+')}/s{seed}": [
            {
                "command": straight.replace("--seed S", f"--seed {seed}"),
                "from_episodes": 0,
                "episodes": 15000,
            }
        ]
        for seed in (0, 1, 2)
    }
    source = tmp_path / "results.json"
    source.write_text(json.dumps(results))
    shutil.copy(RESULTS / "leaderboard.json", tmp_path / "leaderboard.json")
    tool, out = load_tool(), tmp_path / "leaderboard.json"
    argv = ["collect", "--results", str(source), "--task", "spread_low_nearest", "--algo", "mhddpg"]
    assert tool.main([*argv, "--json", str(out), "--replace"]) == 0
    origin = json.loads(out.read_text())["spread_low_nearest"]["mhddpg"]["collected_from"]
    assert len(origin["checked_commands"]) == 3 and "--seed 2" in origin["checked_commands"][2]
    bad = straight.replace("hindsight_goals=final", "hindsight_goals=future")
    protocol["trained_by"][f"spread_low_nearest/{MHDDPG.replace(':', '+')}/s1"][0]["command"] = bad
    source.write_text(json.dumps(results))
    capsys.readouterr()
    assert exit_code(tool.main, [*argv, "--json", str(out), "--replace"]) == 2
    assert "hindsight_goals=future" in one_error_line(capsys)
