"""Evaluation during training (`train --eval-every`): the schedule, training bit-identical with
and without it, validation seeds below the test seeds, evals.csv kept exactly to a resume's
checkpoint and the schedule continued, refused resumes, time-to-success and the plot's lines."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from mh_mujoco.cli import main
from mh_mujoco.evaluate import EVAL_SEED, VALIDATION_SEED, validation_seeds
from mh_mujoco.learn import evals as evals_module
from mh_mujoco.learn.evals import EVAL_COLUMNS, read_evals, run_time_to_success, time_to_success
from mh_mujoco.learn.plot import EVALUATED_LABEL, EXPLORING_LABEL, learning_figure
from mh_mujoco.learn.rundir import latest_checkpoint, load_checkpoint

TASK_FILE = """
from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="evd_tiny", arena="low", num_robots=2, num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=3), LevelSpec(sensitivity=30.0, horizon=2)),
)
"""
LEARN_EARLY = ["--set", "learning_starts=24", "--set", "update_every=8", "--set", "batch_size=16"]
EVAL = ["--eval-every", "12", "--eval-episodes", "10"]
EVALUATED_AT = [16, 24, 40]
"""B = 8: the round ends at or past 12, 24 and 36 are episodes 16, 24 and 40."""


@pytest.fixture(scope="module")
def task_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("task") / "evd_tiny.py"
    path.write_text(TASK_FILE)
    return path


def train(task_file: Path, out: Path, episodes: int, *extra: str, algo: str = "mhddpg") -> int:
    argv = ["train", str(task_file), "--algo", algo, "--episodes", str(episodes)]
    argv += ["--num-envs", "8", "--seed", "3", "--out", str(out), "--no-progress"]
    return main([*argv, *LEARN_EARLY, *extra])


def metric_rows(run_dir: Path) -> list[dict]:
    with (run_dir / "metrics.csv").open(newline="") as handle:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(handle)]


def eval_rows(run_dir: Path) -> list[dict]:
    """evals.csv rows as text, without the wall-clock columns."""
    with (run_dir / "evals.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [{k: v for k, v in r.items() if k not in ("wall_s", "eval_wall_s")} for r in rows]


def snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def assert_same(a, b, where: str = "") -> None:
    """Nested checkpoint states equal exactly (tensors bit for bit)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


@pytest.fixture(scope="module")
def evaluated(task_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("evaluated") / "run"
    assert train(task_file, out, 40, *EVAL, "--checkpoint-every", "16") == 0
    return out


@pytest.fixture(scope="module")
def plain(task_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plain") / "run"
    assert train(task_file, out, 40, "--checkpoint-every", "16") == 0
    return out


def test_evaluations_follow_the_schedule_and_are_recorded(evaluated):
    with (evaluated / "evals.csv").open(newline="") as handle:
        assert tuple(next(csv.reader(handle))) == EVAL_COLUMNS
    rows = read_evals(evaluated)
    assert [row["episode"] for row in rows] == EVALUATED_AT
    assert [row["env_steps"] for row in rows] == [e * 6 for e in EVALUATED_AT]  # T = 3 x 2
    config = json.loads((evaluated / "config.json").read_text())
    assert (config["eval_every"], config["eval_episodes"]) == (12, 10)
    # each row's wall_s is the training time of its episode in metrics.csv (evaluations excluded)
    with (evaluated / "metrics.csv").open(newline="") as handle:
        wall = {int(r["episode"]): float(r["wall_s"]) for r in csv.DictReader(handle)}
    assert [row["wall_s"] for row in rows] == [wall[e] for e in EVALUATED_AT]
    assert all(row["eval_wall_s"] > 0 for row in rows)


def test_training_is_bit_identical_with_and_without_evaluations(evaluated, plain):
    assert metric_rows(evaluated) == metric_rows(plain)
    assert not (plain / "evals.csv").exists()
    with_eval = load_checkpoint(latest_checkpoint(evaluated / "checkpoints"))
    without = load_checkpoint(latest_checkpoint(plain / "checkpoints"))
    assert with_eval["episodes"] == without["episodes"] == 40
    for key in ("learner", "buffers", "counters", "rng", "rounds", "pending_metrics"):
        assert_same(with_eval[key], without[key], key)


def test_an_evaluation_is_what_eval_gives_on_the_validation_seed(evaluated, capsys):
    """The last evaluation (episode 40, the final checkpoint) equals `mh-mujoco eval RUN_DIR
    --seed VALIDATION_SEED` on that checkpoint: the same greedy policy and episodes."""
    capsys.readouterr()
    probe = evaluated.parent / "probe"
    shutil.copytree(evaluated, probe)
    argv = ["eval", str(probe), "--episodes", "10", "--seed", str(VALIDATION_SEED), "--json"]
    assert main(argv) == 0
    figures = json.loads(capsys.readouterr().out)
    last = read_evals(evaluated)[-1]
    for key in EVAL_COLUMNS[4:]:
        assert last[key] == pytest.approx(figures[key], rel=1e-5, abs=1e-9), key


def test_a_flat_learners_evaluation_runs_the_flat_task(task_file, tmp_path, capsys):
    """MADDPG acts on the one-level task: its evaluations are `eval RUN_DIR`'s too."""
    out = tmp_path / "run"
    assert (
        train(task_file, out, 16, "--eval-every", "16", "--eval-episodes", "6", algo="maddpg") == 0
    )
    capsys.readouterr()
    argv = ["eval", str(out), "--episodes", "6", "--seed", str(VALIDATION_SEED), "--json"]
    assert main(argv) == 0
    figures = json.loads(capsys.readouterr().out)
    (only,) = read_evals(out)
    assert only["episode"] == 16
    for key in EVAL_COLUMNS[4:]:
        assert only[key] == pytest.approx(figures[key], rel=1e-5, abs=1e-9), key


def test_validation_episodes_never_use_the_test_seeds(task_file, tmp_path, monkeypatch, capsys):
    used = []
    real = evals_module.run_episodes

    def spy(env, policy, episodes, seed, on_step=None):
        rounds = -(-episodes // env.num_envs)
        used.extend(range(seed, seed + rounds))
        return real(env, policy, episodes, seed, on_step)

    monkeypatch.setattr(evals_module, "run_episodes", spy)
    out = tmp_path / "run"
    assert train(task_file, out, 16, "--eval-every", "8", "--eval-episodes", "70") == 0
    assert used == [VALIDATION_SEED, VALIDATION_SEED + 1] * 2  # 2 evaluations of 2 rounds of 64
    assert max(used) < EVAL_SEED


def test_too_many_validation_episodes_are_refused(task_file, tmp_path, capsys):
    assert VALIDATION_SEED < EVAL_SEED
    assert list(validation_seeds(130, 64)) == [VALIDATION_SEED + r for r in range(3)]
    most = (EVAL_SEED - VALIDATION_SEED) * 64
    assert validation_seeds(most, 64)[-1] == EVAL_SEED - 1
    with pytest.raises(ValueError, match="test episodes"):
        validation_seeds(most + 1, 64)
    out = tmp_path / "run"
    assert train(task_file, out, 8, "--eval-every", "8", "--eval-episodes", str(most + 1)) == 2
    assert "reaching the test episodes' seeds (100000 on)" in one_error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--eval-every", "0"], "--eval-every must be a positive integer, got 0"),
        (["--eval-every", "8", "--eval-episodes", "0"], "--eval-episodes must be a positive"),
        (["--eval-episodes", "8"], "--eval-episodes needs --eval-every"),
    ],
)
def test_bad_eval_flags_are_refused_before_a_run_dir_exists(
    task_file, tmp_path, capsys, extra, fragment
):
    out = tmp_path / "run"
    assert train(task_file, out, 8, *extra) == 2
    assert fragment in one_error_line(capsys)
    assert not out.exists()


def test_resume_keeps_the_evaluations_of_its_checkpoint_and_continues_the_schedule(
    task_file, evaluated, tmp_path
):
    """A run killed after its episode-40 evaluation but before its checkpoint: the resume from
    the checkpoint at 32 drops the rows past it (and a torn line), evaluates at 40 again, and
    ends with the evaluations of the straight run."""
    run = tmp_path / "run"
    shutil.copytree(evaluated, run)
    (run / "checkpoints" / "ckpt_000000040.pt").unlink()
    assert load_checkpoint(latest_checkpoint(run / "checkpoints"))["episodes"] == 32
    with (run / "evals.csv").open("a") as handle:
        handle.write("48,288,9.9,0.1,1,1,0,0,0,0,0,1,1,1\n56,336,1")  # past it, and torn
    assert [row["episode"] for row in read_evals(run)] == [*EVALUATED_AT, 48]
    assert train(task_file, run, 40, "--resume") == 0
    assert eval_rows(run) == eval_rows(evaluated)
    assert metric_rows(run) == metric_rows(evaluated)


def test_a_resume_in_two_parts_evaluates_as_a_straight_run(task_file, evaluated, tmp_path):
    run = tmp_path / "run"
    assert train(task_file, run, 24, *EVAL) == 0
    assert [row["episode"] for row in read_evals(run)] == [16, 24]
    assert train(task_file, run, 40, "--resume", "--eval-every", "12") == 0  # same: accepted
    assert eval_rows(run) == eval_rows(evaluated)


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--eval-every", "16"], "was trained with --eval-every 12, not 16"),
        (["--eval-episodes", "20"], "was trained with --eval-episodes 10, not 20"),
    ],
)
def test_resume_with_other_eval_options_is_refused(
    task_file, evaluated, tmp_path, capsys, extra, fragment
):
    run = tmp_path / "run"
    shutil.copytree(evaluated, run)
    before = snapshot(run)
    assert train(task_file, run, 48, "--resume", *extra) == 2
    assert fragment in one_error_line(capsys)
    assert snapshot(run) == before


def test_resume_adding_evaluations_to_a_run_without_them_is_refused(
    task_file, plain, tmp_path, capsys
):
    run = tmp_path / "run"
    shutil.copytree(plain, run)
    before = snapshot(run)
    assert train(task_file, run, 48, "--resume", "--eval-every", "12") == 2
    assert "was trained with no --eval-every, not 12" in one_error_line(capsys)
    assert snapshot(run) == before


@pytest.mark.parametrize(
    "changes, fragment",
    [
        ({"eval_every": "12"}, "--eval-every must be a positive integer, got '12'"),
        ({"eval_episodes": None}, "eval_every 12 with eval_episodes None"),
    ],
)
def test_resume_with_malformed_stored_eval_options_is_refused(
    task_file, evaluated, tmp_path, capsys, changes, fragment
):
    run = tmp_path / "run"
    shutil.copytree(evaluated, run)
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps(config | changes))
    before = snapshot(run)
    assert train(task_file, run, 48, "--resume") == 2
    line = one_error_line(capsys)
    assert "is not a valid run config" in line and fragment in line
    assert snapshot(run) == before


def test_resume_refuses_an_evals_file_that_is_not_one(task_file, evaluated, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(evaluated, run)
    (run / "evals.csv").write_text("episode,success\n16,0.5\n")
    before = snapshot(run)
    assert train(task_file, run, 48, "--resume") == 2
    assert "is not an evals.csv" in one_error_line(capsys)
    assert snapshot(run) == before


def hand_written(*rows: tuple[int, float, float]) -> list[dict]:
    return [{"episode": e, "wall_s": w, "success_rate": s} for e, w, s in rows]


def test_time_to_success_is_the_first_evaluation_at_or_above_each_rate():
    evals = hand_written(
        (256, 40.5, 0.85), (64, 10.0, 0.3), (128, 20.0, 0.5), (192, 30.0, 0.45), (320, 51.0, 0.8)
    )  # out of order; success dips after reaching 50 %
    assert time_to_success(evals) == {
        "episodes_to_success_50": 128,
        "wall_s_to_success_50": 20.0,
        "episodes_to_success_80": 256,
        "wall_s_to_success_80": 40.5,
        "episodes_to_success_90": None,
        "wall_s_to_success_90": None,
    }
    assert time_to_success([])["episodes_to_success_50"] is None


def test_time_to_success_of_a_run_dir(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    assert run_time_to_success(run) is None  # no evals.csv
    lines = [",".join(EVAL_COLUMNS)]
    for episode, wall, success in ((100, 12.5, 0.2), (200, 25.0, 0.9), (300, 37.5, 1.0)):
        lines.append(f"{episode},{episode * 50},{wall},1.0,{success}" + ",0" * 9)
    (run / "evals.csv").write_text("\n".join(lines) + "\n")
    figures = run_time_to_success(run)
    assert figures["episodes_to_success_50"] == figures["episodes_to_success_90"] == 200
    assert figures["wall_s_to_success_80"] == 25.0


def test_plot_shows_evaluated_success_beside_exploring(evaluated, plain):
    import matplotlib.pyplot as plt

    figure = learning_figure([evaluated])
    try:
        success_axis = figure.axes[2]
        labels = [line.get_label() for line in success_axis.get_lines()]
        assert len(labels) == 2
        assert labels[0].endswith(EXPLORING_LABEL) and labels[1].endswith(EVALUATED_LABEL)
        evaluated_line = success_axis.get_lines()[1]
        assert list(evaluated_line.get_xdata()) == EVALUATED_AT
        expected = [row["success_rate"] for row in read_evals(evaluated)]
        assert np.allclose(evaluated_line.get_ydata(), expected)
        assert evaluated_line.get_linestyle() != success_axis.get_lines()[0].get_linestyle()
        legend = [t.get_text() for t in success_axis.get_legend().get_texts()]
        assert any(EVALUATED_LABEL in t for t in legend)
    finally:
        plt.close(figure)
    figure = learning_figure([plain])
    try:
        assert len(figure.axes[2].get_lines()) == 1
    finally:
        plt.close(figure)


def fake_cell_run(run_dir: Path, evals: list[tuple[int, float, float]] | None) -> Path:
    """A finished cell's run dir as the sweep reads it: eval.json, metrics.csv, evals.csv."""
    run_dir.mkdir(parents=True)
    figures = {key: 0.5 for key in EVAL_COLUMNS[4:]} | {"episodes": 200}
    (run_dir / "eval.json").write_text(json.dumps(figures))
    (run_dir / "metrics.csv").write_text("episode,success,wall_s\n1,0,1.0\n2,1,2.0\n")
    if evals is not None:
        lines = [",".join(EVAL_COLUMNS)]
        for episode, wall, success in evals:
            lines.append(f"{episode},{episode * 40},{wall},1.0,{success}" + ",0" * 9)
        (run_dir / "evals.csv").write_text("\n".join(lines) + "\n")
    return run_dir


def test_results_files_give_each_seeds_time_to_success(tmp_path):
    from mh_mujoco.learn import sweep

    protocol = sweep.Protocol(out=tmp_path, episodes=2, eval_every=640)
    argv = sweep.train_argv(protocol, ("spread_low", "mhddpg", 0), resume=False)
    assert argv[argv.index("--eval-every") + 1] == "640"
    assert "--eval-every" not in sweep.train_argv(
        sweep.Protocol(out=tmp_path), ("spread_low", "mhddpg", 0), resume=False
    )
    reached = fake_cell_run(tmp_path / "s0", [(640, 100.0, 0.6), (1280, 210.0, 0.95)])
    never = fake_cell_run(tmp_path / "s1", [(640, 90.0, 0.1), (1280, 200.0, 0.4)])
    entry = sweep.cell_summary(protocol, [reached, never])
    first, second = entry["time_to_success_per_seed"]
    assert (first["episodes_to_success_50"], first["wall_s_to_success_50"]) == (640, 100.0)
    assert (first["episodes_to_success_90"], first["wall_s_to_success_90"]) == (1280, 210.0)
    assert set(second.values()) == {None}
    plain = sweep.cell_summary(protocol, [fake_cell_run(tmp_path / "s2", None)])
    assert "time_to_success_per_seed" not in plain
