"""`--arena` of `eval`, `rollout` and `demo`: a trained policy's task with only its arena
replaced; a bad arena is one error line; the run's eval.json stays its own figure."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from mh_mujoco.cli import main
from mh_mujoco.demo import CHECKPOINTS_DIR
from mh_mujoco.errors import UserError
from mh_mujoco.learn.policy import check_inputs_fit
from mh_mujoco.learn.profiles import PROFILES
from mh_mujoco.record import read_rollout
from mh_mujoco.sim.arena import check_arena
from mh_mujoco.sim.generate import draw_layout, layout_xml

BUNDLED = CHECKPOINTS_DIR / "spread_high_nearest_path_mhddpg"  # trained on "high"
BAD_ARENA = """<mujoco><worldbody>
  <site name="bounds" type="box" size="2 2 0.01"/>
</worldbody></mujoco>"""
"""An arena with no floor: it breaks rule 'floor' and only it."""
EPISODES = "16"


def eval_json(capsys, *argv: str) -> dict:
    assert main(["eval", *argv, "--episodes", EPISODES, "--seed", "100000", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def generated_arena(tmp_path_factory):
    path = tmp_path_factory.mktemp("arenas") / "pillars_1.xml"
    path.write_text(layout_xml(draw_layout(np.random.default_rng([1, 0]), "pillars"), "pillars_1"))
    return path


def test_own_arena_gives_the_same_figures_and_another_arena_runs(capsys):
    plain = eval_json(capsys, str(BUNDLED))
    own = eval_json(capsys, str(BUNDLED), "--arena", "high")
    assert own.pop("arena") == "high"
    assert own == plain
    mid = eval_json(capsys, str(BUNDLED), "--arena", "mid")
    assert mid["arena"] == "mid" and mid["task"] == plain["task"]
    assert mid["episodes"] == plain["episodes"] == int(EPISODES)
    assert mid["return_mean"] != plain["return_mean"]  # other obstacles, other episodes


def test_a_generated_arena_runs_for_the_policy_and_the_heuristic(capsys, generated_arena):
    policy = eval_json(capsys, str(BUNDLED), "--arena", str(generated_arena))
    assert policy["arena"] == str(generated_arena) and 0.0 <= policy["success_rate"] <= 1.0
    heuristic = eval_json(
        capsys, "spread_high_nearest_path", "--policy", "heuristic", "--arena", str(generated_arena)
    )
    assert heuristic["arena"] == str(generated_arena)
    assert heuristic["success_rate"] >= 0.75  # the arena is open enough for the oracle


@pytest.mark.parametrize(
    "argv",
    [
        ["eval", str(BUNDLED)],
        ["eval", "spread_high", "--policy", "heuristic"],
        ["rollout", str(BUNDLED), "--out", "x.rollout.npz"],
        ["rollout", "spread_high", "--policy", "heuristic", "--out", "x.rollout.npz"],
        ["demo", "--out", "demo_out"],
        ["train", "spread_low", "--algo", "ddpg", "--episodes", "4", "--out", "run"],
    ],
    ids=["eval-run", "eval-task", "rollout-run", "rollout-task", "demo", "train"],
)
def test_a_bad_arena_is_one_error_line_and_writes_nothing(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("bad.xml").write_text(BAD_ARENA)
    first = check_arena("bad.xml")[0]
    assert main([*argv, "--arena", "bad.xml"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: bad.xml: {first}"]  # check-arena's first message
    assert first.rule == "floor"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.xml"]
    assert main([*argv, "--arena", "no_such_arena"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown arena 'no_such_arena'" in err[0] and "mid" in err[0]


def test_eval_with_another_arena_leaves_eval_json_alone(tmp_path, capsys):
    run = tmp_path / "run"
    argv = ["train", "spread_low", "--algo", "mhddpg", "--episodes", "4", "--num-envs", "4"]
    assert main([*argv, "--out", str(run), "--no-progress"]) == 0
    capsys.readouterr()
    before = (run / "eval.json").read_bytes() if (run / "eval.json").exists() else None
    swapped = eval_json(capsys, str(run), "--arena", "mid")
    assert swapped["arena"] == "mid"
    after = (run / "eval.json").read_bytes() if (run / "eval.json").exists() else None
    assert after == before
    plain = eval_json(capsys, str(run))  # without --arena the run's own figure is written
    assert json.loads((run / "eval.json").read_text())["return_mean"] == plain["return_mean"]
    assert "arena" not in plain


def test_a_checkpoint_whose_inputs_do_not_fit_is_refused():
    profile = dataclasses.replace(PROFILES["paper"], cartesian_inputs=False)  # they take D_k
    model = {"levels.0.actor.weights.0": torch.zeros(3, 64, 18)}
    check_inputs_fit(model, [18], [0], profile, "mine.xml")  # fits: nothing raised
    with pytest.raises(UserError, match="arena mine.xml: level 0's .* 14 inputs .* take 18"):
        check_inputs_fit(model, [14], [0], profile, "mine.xml")


def test_demo_plays_a_users_arena_beside_the_heuristic(tmp_path, generated_arena, capsys):
    out = tmp_path / "demo"
    argv = ["demo", "--policy", BUNDLED.name, "--arena", str(generated_arena)]
    assert main([*argv, "--out", str(out), "--episodes", "8"]) == 0
    printed = capsys.readouterr().out
    assert f"re-evaluated on arena {generated_arena}" in printed
    assert "scripted heuristic, the same episodes" in printed
    assert f"view {out}" in printed
    for label in ("policy", "heuristic"):
        rollout = read_rollout(out / f"{label}.rollout.npz")
        assert rollout.header["task_spec"]["arena"] == str(generated_arena)
        assert 'name="pillar_0"' in rollout.scene_xml  # the generated arena's geoms, filmed
        assert (out / f"{label}.mp4").stat().st_size > 10_000


def _metrics(run: Path) -> list[dict]:
    import csv

    with (run / "metrics.csv").open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(handle)]


def test_train_in_another_arena_trains_and_evaluates_there(tmp_path, monkeypatch, capsys):
    """`train --arena FILE` records the file's absolute path as the --set change task.arena,
    trains in it (other metrics than the task's own arena, same seed) and its eval plays it."""
    monkeypatch.chdir(tmp_path)
    layout = draw_layout(np.random.default_rng([2, 0]), "doors")
    Path("mine.xml").write_text(layout_xml(layout, "doors_2"))
    argv = ["train", "spread_mid", "--algo", "mhddpg", "--episodes", "8", "--num-envs", "4"]
    assert main([*argv, "--arena", "mine.xml", "--no-progress"]) == 0
    run = Path(capsys.readouterr().out.strip())
    assert run == Path("runs/spread_mid_in_mine_mhddpg_s0")
    config = json.loads((run / "config.json").read_text())
    assert config["task"]["arena"] == str(tmp_path / "mine.xml")
    assert config["overrides"]["task.arena"] == str(tmp_path / "mine.xml")
    assert main([*argv, "--out", "own", "--no-progress"]) == 0
    capsys.readouterr()
    assert _metrics(run) != _metrics(Path("own"))
    monkeypatch.chdir(tmp_path.parent)  # the stored path finds the file from anywhere
    plain = eval_json(capsys, str(tmp_path / run))
    there = eval_json(capsys, str(tmp_path / run), "--arena", str(tmp_path / "mine.xml"))
    assert there.pop("arena") == str(tmp_path / "mine.xml") and there == plain
    assert (
        eval_json(capsys, str(tmp_path / run), "--arena", "mid")["return_mean"]
        != plain["return_mean"]
    )
    assert main(["train", *argv[1:], "--arena", str(tmp_path / "mine.xml"), "--resume",
                 "--out", str(tmp_path / run), "--episodes", "12", "--no-progress"]) == 0  # fmt: skip


def test_train_in_one_arena_leaves_the_training_family(tmp_path, capsys):
    """A task that trains across arenas trains in the --arena one alone."""
    argv = ["train", "spread_high_nearest_path_arenas", "--algo", "mhddpg", "--profile", "strong"]
    out = tmp_path / "run"
    assert (
        main([*argv, "--arena", "low", "--episodes", "4", "--out", str(out), "--no-progress"]) == 0
    )
    task = json.loads((out / "config.json").read_text())["task"]
    assert task["arena"] == "low" and task["training_arenas"] == []
