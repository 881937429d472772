"""Trainer: run dir contract, checkpoints, resume equivalence, evaluation, refused inputs."""

from __future__ import annotations

import csv
import json

import pytest
import torch

from mh_mujoco.errors import UserError
from mh_mujoco.learn.commands import evaluate
from mh_mujoco.learn.rundir import latest_checkpoint, load_checkpoint
from mh_mujoco.learn.trainer import METRIC_COLUMNS, TrainConfig, train
from mh_mujoco.task import LevelSpec, TaskSpec

TINY = TaskSpec(
    name="tiny",
    arena="low",
    num_robots=2,
    num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=4), LevelSpec(sensitivity=30.0, horizon=3)),
)


def tiny_config(out, algo="mhddpg", episodes=8, **overrides) -> TrainConfig:
    fields = dict(
        task=TINY,
        algo=algo,
        episodes=episodes,
        num_envs=4,
        out=out,
        seed=3,
        update_every=8,
        learning_starts=16,
        batch_size=16,
        buffer_capacity=5000,
        progress=False,
    )
    fields.update(overrides)
    return TrainConfig(**fields)


def metrics(run_dir):
    with (run_dir / "metrics.csv").open() as handle:
        return list(csv.DictReader(handle))


def test_run_dir_contents(tmp_path):
    run_dir = train(tiny_config(tmp_path / "run"))
    config = json.loads((run_dir / "config.json").read_text())
    assert (
        config["algo"] == "mhddpg" and config["seed"] == 3 and config["profile"]["name"] == "paper"
    )
    assert TaskSpec.from_dict(config["task"]) == TINY
    assert {"torch", "numpy", "mujoco"} <= set(config["versions"])
    rows = metrics(run_dir)
    assert list(rows[0]) == list(METRIC_COLUMNS)
    assert [int(r["episode"]) for r in rows] == list(range(1, 9))
    assert int(rows[-1]["env_steps"]) == 8 * TINY.episode_steps
    state = load_checkpoint(latest_checkpoint(run_dir / "checkpoints"))
    assert state["episodes"] == 8 and len(state["buffers"]) == 2
    assert all(u > 0 for u in state["counters"]["updates"])
    assert not list((run_dir / "checkpoints").glob(".*tmp*"))


@pytest.mark.parametrize("algo", ["ddpg", "maddpg", "mhddpg"])
def test_resume_equals_training_straight_through(tmp_path, algo):
    straight = train(tiny_config(tmp_path / "straight", algo=algo, episodes=12))
    chunked = train(tiny_config(tmp_path / "chunked", algo=algo, episodes=4))
    train(tiny_config(tmp_path / "chunked", algo=algo, episodes=8, resume=True))
    train(tiny_config(tmp_path / "chunked", algo=algo, episodes=12, resume=True))

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    assert strip(metrics(chunked)) == strip(metrics(straight))
    a = load_checkpoint(latest_checkpoint(straight / "checkpoints"))
    b = load_checkpoint(latest_checkpoint(chunked / "checkpoints"))
    for key, value in a["learner"]["model"].items():
        torch.testing.assert_close(b["learner"]["model"][key], value, rtol=0, atol=0)
    assert a["counters"] == b["counters"]


@pytest.mark.parametrize("profile", ["paper", "strong"])
def test_the_helper_thread_trains_exactly_what_one_thread_trains(tmp_path, profile):
    """MH-DDPG's upper level updated on the helper thread (learner_threads 2, the default)
    while level 0 plays on: the same metrics, weights, optimiser states and counters as one
    thread, bit for bit (the strong profile draws target noise and delays actor steps)."""
    runs = {
        threads: train(
            tiny_config(
                tmp_path / f"t{threads}", episodes=12, profile=profile, learner_threads=threads
            )
        )
        for threads in (1, 2)
    }

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    assert strip(metrics(runs[1])) == strip(metrics(runs[2]))
    one, two = (load_checkpoint(latest_checkpoint(runs[t] / "checkpoints")) for t in (1, 2))
    for key, value in one["learner"]["model"].items():
        assert torch.equal(two["learner"]["model"][key], value), key
    for mine, theirs in zip(
        one["learner"]["optimizers"], two["learner"]["optimizers"], strict=True
    ):
        for name in ("actor", "critic"):
            states = mine[name]["state"], theirs[name]["state"]
            assert states[0] and states[0].keys() == states[1].keys()
            for index, moments in states[0].items():
                for key, value in moments.items():  # step, exp_avg, exp_avg_sq
                    assert torch.equal(states[1][index][key], value), (name, index, key)
    assert one["counters"] == two["counters"] and one["counters"]["updates"][1] > 0
    assert torch.equal(one["rng"]["noise"], two["rng"]["noise"])


def test_metrics_rows_after_the_checkpoint_are_dropped_on_resume(tmp_path):
    run_dir = train(tiny_config(tmp_path / "run", episodes=4))
    with (run_dir / "metrics.csv").open(
        "a"
    ) as handle:  # a killed run wrote rows past its checkpoint
        handle.write("5,60,-1,0,0,0,0,1.0\n6,72,-1,0")
    train(tiny_config(tmp_path / "run", episodes=8, resume=True))
    assert [int(r["episode"]) for r in metrics(run_dir)] == list(range(1, 9))


def test_evaluate_writes_eval_json(tmp_path):
    run_dir = train(tiny_config(tmp_path / "run", algo="maddpg"))
    result = evaluate(run_dir, episodes=6, seed=1)
    stored = json.loads((run_dir / "eval.json").read_text())
    assert stored == result
    for key in ("success_rate", "coverage", "return_mean", "collisions_mean", "obstacle_hits_mean"):
        assert isinstance(result[key], float)
    assert result["episodes"] == 6
    assert evaluate(run_dir, episodes=6, seed=1) == result  # deterministic


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (dict(algo="ppo"), "unknown algorithm"),
        (dict(profile="fast"), "unknown profile"),
        (dict(episodes=0), "--episodes"),
        (dict(num_envs=0), "--num-envs"),
        (dict(learner_threads=3), "learner_threads"),
    ],
)
def test_bad_flags_raise_user_error(tmp_path, overrides, message):
    with pytest.raises(UserError, match=message):
        train(tiny_config(tmp_path / "run", **overrides))
    assert not (tmp_path / "run").exists()


def test_refusals_leave_the_run_dir_untouched(tmp_path):
    run_dir = train(tiny_config(tmp_path / "run", episodes=4))
    before = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    with pytest.raises(UserError, match="already exists"):
        train(tiny_config(run_dir, episodes=8))
    with pytest.raises(UserError, match="below"):
        train(tiny_config(run_dir, episodes=2, resume=True))
    with pytest.raises(UserError, match="algo"):
        train(tiny_config(run_dir, algo="ddpg", episodes=8, resume=True))
    after = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    assert after == before


def test_resume_without_run_dir_or_checkpoint(tmp_path):
    with pytest.raises(UserError, match="not a run dir"):
        train(tiny_config(tmp_path / "missing", resume=True))
    run_dir = train(tiny_config(tmp_path / "run", episodes=4))
    for path in (run_dir / "checkpoints").glob("*.pt"):
        path.unlink()
    with pytest.raises(UserError, match="no checkpoint"):
        train(tiny_config(run_dir, episodes=8, resume=True))


def test_truncated_checkpoint_is_a_user_error(tmp_path):
    run_dir = train(tiny_config(tmp_path / "run", episodes=4))
    path = latest_checkpoint(run_dir / "checkpoints")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(UserError, match="corrupt or truncated"):
        train(tiny_config(run_dir, episodes=8, resume=True))
    with pytest.raises(UserError, match="corrupt or truncated"):
        evaluate(run_dir, episodes=2, seed=0)
    assert path.read_bytes() == data[: len(data) // 2]


def test_evaluate_unknown_run_dir(tmp_path):
    with pytest.raises(UserError, match="not a run dir"):
        evaluate(tmp_path / "nope", episodes=2, seed=0)
    with pytest.raises(UserError, match="--episodes"):
        evaluate(tmp_path, episodes=0, seed=0)


def test_physics_threads_do_not_change_the_run(tmp_path):
    """`train --threads N` sets MuJoCo's batch threads (a sweep's cell caps them); each env is
    stepped on one thread, so the trained run is the same; a negative count is refused."""
    from mh_mujoco.cli import main

    runs = {}
    for threads in (1, 2):
        out = tmp_path / f"t{threads}"
        argv = ["train", "spread_low", "--algo", "maddpg", "--episodes", "16", "--num-envs", "8"]
        assert main(argv + ["--out", str(out), "--threads", str(threads), "--no-progress"]) == 0
        runs[threads] = (out / "metrics.csv").read_text().splitlines()
    strip = [[",".join(row.split(",")[:-1]) for row in runs[t]] for t in (1, 2)]  # wall_s aside
    assert strip[0] == strip[1] and len(strip[0]) == 1 + 16  # header + one row per episode
    bad = tmp_path / "bad"
    argv = ["train", "spread_low", "--algo", "maddpg", "--episodes", "8", "--threads", "-1"]
    assert main(argv + ["--out", str(bad)]) == 2
    assert not bad.exists()  # refused before anything is written
