"""tools/leaderboard.py: outside rows scored on the suite's episodes, appends that never replace
silently, and the page's aggregates (IQM, stratified bootstrap intervals) from the json."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from leaderboard_tool import exit_code, load_tool, one_error_line

from mh_mujoco import aggregate
from mh_mujoco.env import make_env
from mh_mujoco.evaluate import EVAL_SEED
from mh_mujoco.leaderboard_page import END, START
from mh_mujoco.scoring import score_policy
from mh_mujoco.suite import FIGURES, FINGERPRINTS, SUITE_NAME, SUITE_VERSION

ROOT = Path(__file__).resolve().parents[1]
POLICY_FILE = '''
import numpy as np

GOALS = 3


def greedy(observations):
    """Each robot heads for its nearest goal, slowing down on it."""
    actions = {}
    for agent, obs in observations.items():
        pairs = obs[4 : 4 + 2 * GOALS].reshape(GOALS, 2)
        distance, angle = pairs[pairs[:, 0].argmin()]
        u = min(1.0, 4.0 * distance) * np.array([np.cos(angle), np.sin(angle)])
        actions[agent] = np.array([0.0, max(-u[0], 0), max(u[0], 0), max(-u[1], 0), max(u[1], 0)])
    return actions


def still(observations):
    return {agent: np.array([1.0, 0, 0, 0, 0]) for agent in observations}


def wrong(observations):
    return {agent: np.zeros(3) for agent in observations}
'''


def test_an_outside_callable_is_scored_and_appended_never_replaced_silently(
    tmp_path, monkeypatch, capsys
):
    (tmp_path / "mine.py").write_text(POLICY_FILE)
    monkeypatch.chdir(tmp_path)
    tool, board = load_tool(), tmp_path / "leaderboard.json"
    common = ["--tasks", "spread_low_nearest", "--eval-episodes", "8", "--json", str(board)]
    assert tool.main(["score", "--name", "greedy", "--policy", "mine.py:greedy", *common]) == 0
    assert tool.main(["score", "--name", "still", "--policy", "mine:still", *common]) == 0
    data = json.loads(board.read_text())
    assert data["suite"] == {"name": SUITE_NAME, "version": SUITE_VERSION}
    greedy = data["spread_low_nearest"]["external/greedy"]
    still = data["spread_low_nearest"]["external/still"]
    for cell in (greedy, still):
        assert cell["source"] == "score" and cell["seeds"] == 1 and cell["frames"] is None
        assert cell["eval_episodes"] == 8 and cell["eval_seed"] == EVAL_SEED
        assert cell["fingerprint"] == FINGERPRINTS["spread_low_nearest"]
        assert set(cell["per_seed"]) == set(FIGURES) and all(
            len(values) == 1 for values in cell["per_seed"].values()
        )
    # the callable's actions reach the robots: heading for goals covers them, standing does not
    assert greedy["mean"]["coverage"] > still["mean"]["coverage"] + 0.2
    assert (
        greedy["mean"]["worst_goal_distance_median_m"]
        < still["mean"]["worst_goal_distance_median_m"]
    )

    before = board.read_bytes()
    capsys.readouterr()
    argv = ["score", "--name", "greedy", "--policy", "mine:still", *common]
    assert exit_code(tool.main, argv) == 2
    assert "--replace" in one_error_line(capsys) and board.read_bytes() == before
    assert tool.main([*argv, "--replace"]) == 0
    replaced = json.loads(board.read_text())["spread_low_nearest"]["external/greedy"]
    assert replaced["per_seed"] == still["per_seed"]


def test_a_broken_outside_policy_is_one_line_and_nothing_written(tmp_path, monkeypatch, capsys):
    (tmp_path / "mine.py").write_text(POLICY_FILE)
    monkeypatch.chdir(tmp_path)
    tool, board = load_tool(), tmp_path / "leaderboard.json"
    common = ["--tasks", "spread_low", "--eval-episodes", "2", "--json", str(board)]
    for policy, says in (
        ("mine:wrong", "(5,)"),
        ("mine:absent", "no callable"),
        ("nosuchmodule:act", "cannot import"),
        ("mine", "module:function"),
    ):
        assert exit_code(tool.main, ["score", "--name", "bad", "--policy", policy, *common]) == 2
        assert says in one_error_line(capsys)
    for argv, says in (
        (["score", "--name", "bad/x", "--policy", "mine:still", *common], "external/<name>"),
        (
            ["score", "--name", "ok", "--policy", "mine:still", "--tasks", "spread_low_assigned"],
            "suite",
        ),
        (["score", "--name", "ok", "--policy", "mine:still", "--eval-episodes", "0"], "positive"),
    ):
        assert exit_code(tool.main, argv) == 2
        assert says in one_error_line(capsys)
    assert not board.exists()


def test_the_callable_sees_the_suites_episodes_as_pettingzoo_observations():
    seen = []

    def record(observations):
        seen.append(observations)
        return {agent: np.array([1.0, 0, 0, 0, 0]) for agent in observations}

    score_policy("spread_low", record, episodes=3, name="record")
    first = make_env("spread_low", num_envs=3, seed=EVAL_SEED, flat=True).reset(seed=EVAL_SEED)
    assert len(seen) == 3 * 40 and list(seen[0]) == ["robot_0", "robot_1", "robot_2"]
    for b in range(3):
        for i in range(3):
            np.testing.assert_array_equal(seen[b][f"robot_{i}"], first[b, i])


def test_a_policy_scored_on_the_validation_episodes_is_never_aggregated():
    """`validation=True` plays the validation episodes (reset seeds from VALIDATION_SEED), for
    choosing a configuration; a cell of them is shown, not aggregated."""
    from mh_mujoco.evaluate import VALIDATION_SEED
    from mh_mujoco.leaderboard import make_cell, on_protocol

    seen = []

    def record(observations):
        seen.append(observations)
        return {agent: np.array([1.0, 0, 0, 0, 0]) for agent in observations}

    scored = score_policy("spread_low", record, episodes=2, validation=True)
    assert scored["seed"] == VALIDATION_SEED
    env = make_env("spread_low", num_envs=2, seed=VALIDATION_SEED, flat=True)
    np.testing.assert_array_equal(seen[0]["robot_0"], env.reset(seed=VALIDATION_SEED)[0, 0])
    test = {**score_policy("spread_low", record, episodes=2), "episodes": 200}
    for evaluation, counted in ((test, True), ({**scored, "episodes": 200}, False)):
        cell = make_cell(
            [evaluation], task="spread_low", source="score", frames=600_000, config={}, command=""
        )
        assert on_protocol("spread_low", cell) is counted


def cell(scores: list[float], *, episodes: int = 200, frames: int | None = 600_000) -> dict:
    """A hand-written cell: success at every radius and coverage equal to the score."""
    per_seed = {key: list(scores) for key in FIGURES}
    per_seed["worst_goal_distance_median_m"] = [0.5] * len(scores)
    per_seed["collisions_mean"] = per_seed["obstacle_hits_mean"] = [0.0] * len(scores)
    return {
        "source": "train" if frames else "reference",
        "seeds": len(scores),
        "frames": frames,
        "eval_episodes": episodes,
        "eval_seed": 100000,
        "per_seed": per_seed,
        "mean": {key: float(np.mean(values)) for key, values in per_seed.items()},
    }


def board_file(tmp_path: Path) -> Path:
    data = {
        "suite": {"name": SUITE_NAME, "version": SUITE_VERSION},
        "spread_low": {
            "maddpg": cell([0.1, 0.2, 0.9, 1.0]),
            "ddpg": cell([0.0, 0.0, 0.3]),
            "heuristic": cell([1.0], frames=None),
            "external/short": cell([0.5, 0.5], episodes=8),
        },
        "spread_mid": {
            "maddpg": cell([0.3, 0.4, 0.5, 0.6]),
            "ddpg": cell([0.6, 0.6, 0.6]),
            "external/short": cell([0.5, 0.5], episodes=8),
        },
    }
    path = tmp_path / "leaderboard.json"
    path.write_text(json.dumps(data))
    return path


def aggregate_row(page: str, algorithm: str) -> list[float]:
    (line,) = [row for row in page.splitlines() if row.startswith(f"| {algorithm} | 2 |")]
    return [float(number) for number in re.findall(r"\d+\.\d+", line)]


def test_render_gives_the_iqm_and_intervals_of_a_handwritten_board(tmp_path):
    tool, path = load_tool(), board_file(tmp_path)
    out, figure = tmp_path / "docs" / "LEADERBOARD.md", tmp_path / "docs" / "figures" / "p.png"
    out.parent.mkdir()
    out.write_text(f"# Mine\n\nkept words\n\n{START}\nold text\n{END}\n\nfooter words\n")
    argv = ["render", "--json", str(path), "--out", str(out), "--figure", str(figure)]
    assert tool.main(argv) == 0
    page = out.read_text()
    assert page.startswith("# Mine\n\nkept words\n") and page.endswith("footer words\n")
    assert "old text" not in page and "![performance profile](figures/p.png)" in page
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # maddpg's 8 runs sorted: 0.1 0.2 | 0.3 0.4 0.5 0.6 | 0.9 1.0 -> IQM 0.45; task means .55, .45
    iqm, iqm_low, iqm_high, mean, mean_low, mean_high = aggregate_row(page, "maddpg")
    assert (
        (iqm, mean) == (45.0, 50.0) and iqm_low <= iqm <= iqm_high and mean_low <= mean <= mean_high
    )
    # ddpg's 6 runs: int(1.5) = 1 cut from each end of 0 0 0.3 0.6 0.6 0.6 -> 0.375; means .1, .6
    iqm, iqm_low, iqm_high, mean, *_ = aggregate_row(page, "ddpg")
    assert (iqm, mean) == (37.5, 35.0) and iqm_low <= iqm <= iqm_high
    assert "- heuristic: spread_mid" in page and "- external/short: spread_low, spread_mid" in page
    assert "| external/short * |" in page
    assert tool.main(argv) == 0 and out.read_text() == page  # seeded: the same page again


def test_rows_are_aggregated_on_the_tasks_they_all_ran_while_others_are_missing(tmp_path):
    """A sweep under way: ddpg on three tasks, maddpg on two of them, mhddpg on one. Each set
    of tasks a trained row ran gets its table with every row that ran all of them; the set
    comparing the most cells comes first and is the one plotted; no row is dropped from the
    page because another task lacks it."""
    from mh_mujoco.leaderboard import aggregate_task_sets, aggregated_scores

    tool = load_tool()
    reference = {"heuristic": cell([1.0], frames=None)}
    board = {
        "suite": {"name": SUITE_NAME, "version": SUITE_VERSION},
        "spread_low": {"ddpg": cell([0.2]), "maddpg": cell([0.8]), "mhddpg": cell([0.9])},
        "spread_mid": {"ddpg": cell([0.4]), "maddpg": cell([0.6])},
        "spread_high": {"ddpg": cell([0.0])},
        "warehouse": {},
    }
    for task in ("spread_low", "spread_mid", "spread_high", "warehouse"):
        board[task].update(reference)
    assert aggregate_task_sets(board) == [
        ["spread_low", "spread_mid", "spread_high"],  # ddpg, heuristic: 2 rows x 3 tasks
        ["spread_low", "spread_mid"],  # ddpg, maddpg, heuristic: 3 x 2, fewer tasks
        ["spread_low"],  # 4 x 1
    ]
    scores, lacking = aggregated_scores(board, ["spread_low", "spread_mid"])
    assert sorted(scores) == ["ddpg", "heuristic", "maddpg"]
    assert lacking == {"mhddpg": ["spread_mid"]}
    assert sorted(aggregated_scores(board, ["spread_low"])[0]) == [
        "ddpg",
        "heuristic",
        "maddpg",
        "mhddpg",
    ]
    # the references join the sets they cover; with no trained row, every task is one set
    references = {"suite": board["suite"], "spread_high": reference, "warehouse": reference}
    assert aggregate_task_sets(references) == [["spread_high", "warehouse"]]
    path, out = tmp_path / "board.json", tmp_path / "page.md"
    path.write_text(json.dumps(board))
    argv = ["render", "--json", str(path), "--out", str(out), "--figure", str(tmp_path / "p.png")]
    assert tool.main(argv) == 0
    page = out.read_text()
    tables = re.findall(r"^### Over (\d) tasks?: (.*)$", page, flags=re.MULTILINE)
    assert [count for count, _ in tables] == ["3", "2", "1"]
    for count, names in tables:
        section = page.split(f"### Over {count} task")[1].split("###")[0]
        rows = re.findall(r"^\| (\S+) \| (\d) \|", section, flags=re.MULTILINE)
        assert {n for _, n in rows} == {count}, names
        ran = {"3": {"ddpg"}, "2": {"ddpg", "maddpg"}, "1": {"ddpg", "maddpg", "mhddpg"}}[count]
        assert {algo for algo, _ in rows} - {"heuristic", "random"} == ran
    assert "- mhddpg: spread_mid, spread_high" in page  # lacking in the 3-task table
    assert "warehouse" not in page.split("## Aggregates")[1].split("## Cost")[0]


def test_render_refuses_a_broken_board_with_one_line(tmp_path, capsys):
    tool = load_tool()
    path = board_file(tmp_path)
    good = json.loads(path.read_text())
    out = tmp_path / "page.md"
    figure = tmp_path / "profile.png"
    cases = []
    bad = json.loads(json.dumps(good))
    bad["spread_low"]["maddpg"]["per_seed"]["success_rate_at_0.1m"][0] = 1.5
    cases.append((bad, "outside [0, 1]"))
    bad = json.loads(json.dumps(good))
    bad["suite"]["version"] = SUITE_VERSION + 1
    cases.append((bad, "version"))
    bad = json.loads(json.dumps(good))
    bad["spread_low_assigned"] = {}
    cases.append((bad, "not a suite task"))
    bad = json.loads(json.dumps(good))
    bad["spread_low"]["sarsa"] = good["spread_low"]["ddpg"]
    cases.append((bad, "unknown algorithm"))
    bad = json.loads(json.dumps(good))
    del bad["spread_mid"]["ddpg"]["mean"]["coverage"]
    cases.append((bad, "mean lacks a number for coverage"))
    for data, says in cases:
        path.write_text(json.dumps(data))
        argv = ["render", "--json", str(path), "--out", str(out), "--figure", str(figure)]
        assert exit_code(tool.main, argv) == 2
        assert says in one_error_line(capsys)
    path.write_text("{ not json")
    assert (
        exit_code(
            tool.main, ["render", "--json", str(path), "--out", str(out), "--figure", str(figure)]
        )
        == 2
    )
    assert "JSON" in one_error_line(capsys)
    assert (
        exit_code(
            tool.main,
            [
                "render",
                "--json",
                str(tmp_path / "none.json"),
                "--out",
                str(out),
                "--figure",
                str(figure),
            ],
        )
        == 2
    )
    assert "no such file" in one_error_line(capsys)
    assert not out.exists() and not figure.exists()


def test_the_aggregates_follow_rliables_definitions():
    skewed = np.array([100.0, 0, 3, 0, 10, 1, 0, 2])  # sorted 0 0 | 0 1 2 3 | 10 100
    assert aggregate.iqm(skewed) == pytest.approx(1.5)
    assert aggregate.iqm(np.array([100.0, 0, 3, 1, 2])) == pytest.approx(2.0)  # int(1.25) = 1 cut
    constant = {"a": np.full(3, 0.2), "b": np.full(3, 0.8)}
    row = aggregate.interval_estimates(constant, reps=500)
    assert row["iqm"] == row["iqm_low"] == row["iqm_high"] == pytest.approx(0.5)
    # stratified: a task's resamples never take another task's runs, so per-task constants
    # keep the mean fixed while a pooled resample would not
    assert row["mean_low"] == row["mean_high"] == pytest.approx(0.5)
    profile, low, high = aggregate.performance_profile(constant, np.array([0.1, 0.5, 0.9]))
    np.testing.assert_allclose(profile, [1.0, 0.5, 0.0])
    np.testing.assert_allclose(low, profile) and np.testing.assert_allclose(high, profile)


def test_run_plans_the_learners_references_and_benchmarl(tmp_path, capsys):
    tool = load_tool()
    algos = "maddpg,mhddpg,heuristic,benchmarl/mappo"
    argv = ["run", "--dry-run", "--algos", algos, "--tasks", "spread_low_nearest", "--seeds", "0"]
    assert tool.main([*argv, "--out", str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    assert "mh-mujoco train spread_low_nearest --algo maddpg --seed 0 --episodes 15000" in out
    assert "--profile strong" in out and "--update-every 16" in out  # mhddpg's recipe
    assert (
        "mh-mujoco eval spread_low_nearest --policy heuristic --episodes 200 --seed 100000" in out
    )
    assert "algorithm=mappo task=mh_mujoco/spread_low_nearest seed=0" in out
    assert "experiment.max_n_frames=600000" in out
    assert not (tmp_path / "runs").exists()


def test_run_scores_the_references_into_the_board_and_refuses_them_again(tmp_path, capsys):
    tool, board = load_tool(), tmp_path / "leaderboard.json"
    argv = ["run", "--algos", "heuristic,random", "--tasks", "spread_low", "--eval-episodes", "4"]
    argv += ["--out", str(tmp_path / "runs"), "--json", str(board)]
    assert tool.main(argv) == 0
    cells = json.loads(board.read_text())["spread_low"]
    assert set(cells) == {"heuristic", "random"}
    assert cells["heuristic"]["source"] == "reference" and cells["heuristic"]["eval_episodes"] == 4
    assert cells["heuristic"]["mean"]["coverage"] > cells["random"]["mean"]["coverage"]
    assert "--policy heuristic --episodes 4 --seed 100000" in cells["heuristic"]["command"]
    before = board.read_bytes()
    capsys.readouterr()
    assert exit_code(tool.main, argv) == 2
    assert "spread_low / heuristic" in one_error_line(capsys) and board.read_bytes() == before


def test_docs_leaderboard_is_the_render_of_its_json(tmp_path):
    """docs/LEADERBOARD.md is generated: its text is `render`'s output of the committed json."""
    page = tmp_path / "docs" / "LEADERBOARD.md"
    page.parent.mkdir()
    page.write_text((ROOT / "docs" / "LEADERBOARD.md").read_text())
    figure = tmp_path / "docs" / "figures" / "leaderboard_profile.png"
    argv = ["render", "--json", str(ROOT / "docs/results/leaderboard.json"), "--out", str(page)]
    assert load_tool().main([*argv, "--figure", str(figure)]) == 0
    assert page.read_text() == (ROOT / "docs" / "LEADERBOARD.md").read_text()


def test_merge_brings_another_files_cells_in_and_never_replaces_silently(tmp_path, capsys):
    tool = load_tool()
    source = json.loads(board_file(tmp_path).read_text())
    mine = {
        "suite": source["suite"],
        "spread_low": {"heuristic": source["spread_low"]["heuristic"]},
    }
    theirs = {"suite": source["suite"], "spread_mid": source["spread_mid"]}
    first, other, target = (tmp_path / f"{name}.json" for name in ("mine", "theirs", "board"))
    first.write_text(json.dumps(mine))
    other.write_text(json.dumps(theirs))
    assert tool.main(["merge", str(first), "--json", str(target)]) == 0  # a new board
    assert tool.main(["merge", str(other), "--json", str(target)]) == 0
    merged = json.loads(target.read_text())
    assert merged["spread_mid"] == source["spread_mid"]
    assert merged["spread_low"] == mine["spread_low"]
    before = target.read_bytes()
    assert tool.main(["merge", str(other), "--json", str(target)]) == 0  # the same cells again
    assert target.read_bytes() == before
    changed = json.loads(json.dumps(theirs))
    changed["spread_mid"]["ddpg"]["seeds"] = 2
    changed["spread_mid"]["ddpg"]["per_seed"] = {
        key: values[:2] for key, values in changed["spread_mid"]["ddpg"]["per_seed"].items()
    }
    other.write_text(json.dumps(changed))
    capsys.readouterr()
    assert exit_code(tool.main, ["merge", str(other), "--json", str(target)]) == 2
    assert "spread_mid / ddpg" in one_error_line(capsys) and target.read_bytes() == before
    broken = json.loads(json.dumps(theirs))
    broken["spread_mid"]["ddpg"]["per_seed"]["success_rate_at_0.1m"][0] = 1.5
    other.write_text(json.dumps(broken))
    assert exit_code(tool.main, ["merge", str(other), "--json", str(target), "--replace"]) == 2
    assert "outside [0, 1]" in one_error_line(capsys) and target.read_bytes() == before


def test_a_learner_cell_says_which_runs_a_cut_sweep_resumed(tmp_path):
    """A sweep cut after seed 0's first 4 episodes, run again to 8 episodes and seed 1: seed 0
    is resumed from its checkpoint and the cell says so (`resumed_from`); seed 1, trained
    straight, is not listed; a sweep that resumes nothing records no such key."""
    tool = load_tool()
    board, runs = tmp_path / "leaderboard.json", tmp_path / "runs"
    common = ["run", "--tasks", "spread_low", "--algos", "ddpg", "--eval-episodes", "4"]
    common += ["--num-envs", "4", "--jobs", "1", "--out", str(runs)]
    first = [*common, "--seeds", "0", "--frames", "160", "--json", str(tmp_path / "cut.json")]
    assert tool.main(first) == 0
    assert (
        "resumed_from"
        not in json.loads((tmp_path / "cut.json").read_text())["spread_low"]["ddpg"]["config"]
    )
    assert tool.main([*common, "--seeds", "0,1", "--frames", "320", "--json", str(board)]) == 0
    cell = json.loads(board.read_text())["spread_low"]["ddpg"]
    assert cell["seeds"] == 2 and cell["config"]["resumed_from"] == {"0": [4]}
    evaluation = json.loads((runs / "ddpg/spread_low/ddpg/s0/eval.json").read_text())
    assert evaluation["trained_episodes"] == 8


def test_a_documented_tuned_configuration_is_its_own_aggregated_row(tmp_path, capsys):
    """`benchmarl/maddpg-tuned` runs BenchMARL's MADDPG with its documented changes, in folders
    of their own, and is aggregated beside the published row; any other change is shown, not
    aggregated, and an algorithm without a tuned configuration has no such row."""
    from mh_mujoco.errors import UserError
    from mh_mujoco.leaderboard import BENCHMARL_TUNED, benchmarl_row, check_algorithm, on_protocol

    tool, tuned = load_tool(), BENCHMARL_TUNED["maddpg"]
    argv = ["run", "--dry-run", "--algos", "benchmarl/maddpg,benchmarl/maddpg-tuned"]
    argv += ["--tasks", "spread_low", "--seeds", "0", "--out", str(tmp_path / "runs")]
    assert tool.main(argv) == 0
    trains = [
        line for line in capsys.readouterr().out.splitlines() if "mh_mujoco.benchmarl " in line
    ]
    published, changed = trains
    assert not any(item in published for item in tuned.overrides)
    assert changed.endswith(shlex.join(tuned.overrides))
    folders = [re.search(r"save_folder=(\S+)", line).group(1) for line in trains]
    assert Path(folders[0]).name == "s0" and Path(folders[1]).name.startswith("s0-")

    assert benchmarl_row("maddpg", tuned.recorded) == "benchmarl/maddpg-tuned"
    assert benchmarl_row("maddpg", {**tuned.recorded, "experiment.lr": 0.1}) == "benchmarl/maddpg"
    assert benchmarl_row("mappo", tuned.recorded) == "benchmarl/mappo"
    with pytest.raises(UserError, match="valid: .*benchmarl/maddpg-tuned"):
        check_algorithm("benchmarl/mappo-tuned")

    def benchmarl(scores, algorithm, changes):
        config = {"algorithm": algorithm, "changes_from_published": changes}
        return {**cell(scores), "source": "benchmarl", "config": config}

    board = {
        "suite": {"name": SUITE_NAME, "version": SUITE_VERSION},
        "spread_low": {
            "benchmarl/maddpg": benchmarl([0.0, 0.1], "maddpg", {}),
            "benchmarl/maddpg-tuned": benchmarl([0.5, 0.7], "maddpg", tuned.recorded),
            "benchmarl/mappo": benchmarl([0.9, 0.9], "mappo", tuned.recorded),
        },
    }
    cells = board["spread_low"]
    assert [on_protocol("spread_low", cells[algo]) for algo in cells] == [True, True, False]
    path, out = tmp_path / "board.json", tmp_path / "page.md"
    path.write_text(json.dumps(board))
    argv = ["render", "--json", str(path), "--out", str(out), "--figure", str(tmp_path / "p.png")]
    assert tool.main(argv) == 0
    page = out.read_text()
    aggregates = page.split("## Aggregates")[1].split("## Tuned configurations")[0]
    assert "| benchmarl/maddpg-tuned | 1 | 2 | 60.0" in aggregates
    assert "| benchmarl/maddpg | 1 | 2 |" in aggregates and "| benchmarl/mappo |" not in aggregates
    assert "- benchmarl/mappo: spread_low" in aggregates  # changed, so not aggregated
    tuned_part = page.split("## Tuned configurations")[1].split("## Cost")[0]
    changes = " ".join(f"`{item}`" for item in tuned.overrides)
    assert f"- benchmarl/maddpg-tuned: the published configuration with {changes};" in tuned_part
    assert "| benchmarl/mappo * |" in page
