"""Rollout files: recording, round trip, and refusal of broken files (docs/FORMATS.md)."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.cli import main
from mh_mujoco.errors import UserError
from mh_mujoco.evaluate import run_episodes
from mh_mujoco.policies import HeuristicPolicy, RandomPolicy
from mh_mujoco.record import (
    ARRAY_SCHEMA,
    FORMAT,
    VERSION,
    RolloutError,
    RolloutRecorder,
    read_rollout,
    write_rollout,
)
from mh_mujoco.viewer.browse import find_rollouts


def record(task: str, *, flat: bool, episodes: int, num_envs: int, seed: int = 0):
    env = mh_mujoco.make_env(task, num_envs=num_envs, seed=seed, flat=flat)
    policy = HeuristicPolicy(env) if flat else RandomPolicy(np.random.default_rng(seed))
    recorder = RolloutRecorder(env, episodes)
    results = run_episodes(env, recorder.wrap(policy), episodes, seed, on_step=recorder.on_step)
    return env, results, recorder.rollout(policy="test", seed=seed)


@pytest.fixture(scope="module")
def hierarchical(tmp_path_factory):
    env, results, rollout = record("spread_mid", flat=False, episodes=3, num_envs=2)
    path = write_rollout(tmp_path_factory.mktemp("rollouts") / "h.rollout.npz", rollout)
    return env, results, rollout, path


def test_recording_matches_the_episodes(hierarchical):
    env, results, rollout, _ = hierarchical
    a = rollout.arrays
    e, f = 3, env.episode_steps + 1
    assert a["qpos"].shape == (e, f, env.scene.model.nq)
    assert a["abstract_xy"].shape == (e, f, env.num_levels - 1, env.num_robots, 2)
    for key, name in (
        ("return", "episode_return"),
        ("success", "success"),
        ("coverage", "episode_coverage"),
        ("collisions", "collisions"),
    ):
        np.testing.assert_allclose(a[name], results[key])
    # the last frame's coverage is the episode's coverage (same goals, same radius)
    np.testing.assert_allclose(a["coverage"][:, -1], results["coverage"])
    # body poses agree with the planar positions the env reported
    robots = rollout.header["robot_bodies"]
    np.testing.assert_allclose(a["body_pos"][:, :, robots, :2], a["robot_xy"], atol=1e-5)
    # the top level acts once per H_0 real steps; the real level at every frame but 0
    assert a["acted"][:, 1:, 0].all() and not a["acted"][:, 0].any()
    assert a["acted"][0, :, 1].sum() == env.horizons[1]
    # goals are where the green markers are
    goals = rollout.header["goal_bodies"]
    np.testing.assert_allclose(a["body_pos"][:, 0, goals, :2], a["goals"], atol=1e-6)


def test_round_trip(hierarchical):
    _, _, rollout, path = hierarchical
    back = read_rollout(path)
    assert back.header["format"] == FORMAT and back.header["version"] == VERSION
    assert back.header["task"] == "spread_mid" and back.num_episodes == 3
    for name in ARRAY_SCHEMA:
        np.testing.assert_array_equal(back.arrays[name], rollout.arrays[name])
    assert back.scene_xml == rollout.scene_xml and back.assets == rollout.assets
    model = back.load_model()  # the file alone is enough to rebuild the scene
    assert model.nbody == len(back.header["body_names"])
    assert back.frame_stats(0, 5)["coverage"] == pytest.approx(float(back.arrays["coverage"][0, 5]))


def test_truncated_file_is_refused(hierarchical, tmp_path):
    data = hierarchical[3].read_bytes()
    broken = tmp_path / "truncated.rollout.npz"
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(RolloutError, match="truncated or corrupt"):
        read_rollout(broken)


def test_corrupt_bytes_are_refused(hierarchical, tmp_path):
    data = bytearray(hierarchical[3].read_bytes())
    with zipfile.ZipFile(hierarchical[3]) as zf:
        info = zf.getinfo("arrays/qpos.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 10
    data[start : start + 8] = bytes(b ^ 0xFF for b in data[start : start + 8])
    broken = tmp_path / "corrupt.rollout.npz"
    broken.write_bytes(bytes(data))
    with pytest.raises(RolloutError, match="corrupt"):
        read_rollout(broken)


def test_foreign_zip_and_wrong_version_are_refused(hierarchical, tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(RolloutError, match="foreign zip"):
        read_rollout(foreign)
    not_zip = tmp_path / "text.npz"
    not_zip.write_text("hello")
    with pytest.raises(RolloutError, match="not a readable zip"):
        read_rollout(not_zip)
    newer = tmp_path / "newer.rollout.npz"
    with zipfile.ZipFile(hierarchical[3]) as src, zipfile.ZipFile(newer, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "header.json":
                data = json.dumps(dict(json.loads(data), version=VERSION + 1)).encode()
            dst.writestr(item, data)
    with pytest.raises(RolloutError, match=f"version {VERSION + 1} is not supported"):
        read_rollout(newer)
    with pytest.raises(RolloutError, match="no such rollout file"):
        read_rollout(tmp_path / "missing.rollout.npz")
    # every message is one line (the CLI prints it as `error: ...`)
    for path in (foreign, not_zip, newer):
        with pytest.raises(UserError) as info:
            read_rollout(path)
        assert "\n" not in str(info.value)


def test_find_rollouts_stays_inside_the_root(hierarchical, tmp_path):
    inside = tmp_path / "root" / "runs" / "a"
    inside.mkdir(parents=True)
    (inside / "r.rollout.npz").write_bytes(hierarchical[3].read_bytes())
    np.savez(inside / "weights.npz", w=np.ones(2))  # a foreign npz is not listed
    outside = tmp_path / "outside.rollout.npz"
    outside.write_bytes(hierarchical[3].read_bytes())
    (tmp_path / "root" / "escape.rollout.npz").symlink_to(outside)
    found = find_rollouts(tmp_path / "root")
    assert found == [(inside / "r.rollout.npz").resolve()]


def test_cli_rollout_and_user_errors(tmp_path, capsys):
    out = tmp_path / "heuristic.rollout.npz"
    assert (
        main(
            ["rollout", "spread_low", "--policy", "heuristic", "--episodes", "2", "--out", str(out)]
        )
        == 0
    )
    rollout = read_rollout(out)
    assert rollout.num_episodes == 2 and rollout.header["policy"] == "heuristic"
    assert rollout.arrays["success"].mean() == 1.0  # the oracle solves the low arena
    capsys.readouterr()
    cases = [
        ["rollout", "spread_low", "--policy", "random", "--out", str(tmp_path / "x.txt")],
        ["rollout", "spread_low", "--policy", "random", "--out", str(tmp_path / "no" / "x.npz")],
        ["rollout", "spread_low", "--out", str(tmp_path / "x.npz")],
        ["rollout", str(tmp_path), "--out", str(tmp_path / "x.npz")],
        ["render", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x.mp4")],
        ["render", str(out), "--out", str(tmp_path / "x.avi")],
        ["render", str(out), "--out", str(tmp_path / "x.png"), "--frames", "0,99"],
        ["view", str(tmp_path / "missing")],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, (argv, err)
    assert not (tmp_path / "x.npz").exists()


def test_rollout_of_a_run_dir_is_hierarchical(tmp_path):
    from mh_mujoco.learn.trainer import TrainConfig, train

    run = tmp_path / "run"
    train(
        TrainConfig(
            task="spread_low",
            algo="mhddpg",
            episodes=2,
            num_envs=2,
            out=run,
            progress=False,
            learning_starts=64,
            batch_size=32,
        )
    )
    out = tmp_path / "run.rollout.npz"
    assert main(["rollout", str(run), "--episodes", "2", "--seed", "5", "--out", str(out)]) == 0
    rollout = read_rollout(out)
    assert rollout.header["num_levels"] == 2 and rollout.header["policy"].startswith("mhddpg:")
    a = rollout.arrays
    # deterministic: the same run dir and seed give the same episodes
    again = tmp_path / "again.rollout.npz"
    assert main(["rollout", str(run), "--episodes", "2", "--seed", "5", "--out", str(again)]) == 0
    np.testing.assert_array_equal(read_rollout(again).arrays["qpos"], a["qpos"])
    # in paper mode the real robots chase the abstract robots' positions: subgoals == abstract
    np.testing.assert_allclose(a["subgoals"][:, 1:], a["abstract_xy"][:, 1:])
