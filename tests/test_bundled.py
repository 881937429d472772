"""The bundled policies (assets/checkpoints/) and `mh-mujoco demo`, the README's main job."""

from __future__ import annotations

import json

import pytest

from mh_mujoco.cli import main
from mh_mujoco.demo import CHECKPOINTS_DIR, DEFAULT_POLICY, bundled_policies
from mh_mujoco.record import read_rollout

EXPECTED = [
    f"{task}_{algo}"
    for task in ("spread_low", "spread_mid", "spread_high")
    for algo in ("ddpg", "maddpg", "mhddpg")
]


def test_every_paper_arena_has_maddpg_and_mhddpg():
    assert set(EXPECTED) <= set(bundled_policies())
    assert DEFAULT_POLICY in bundled_policies()


@pytest.mark.parametrize("name", EXPECTED)
def test_bundled_policy_reproduces_its_eval_on_other_seeds(name, capsys):
    policy_dir = CHECKPOINTS_DIR / name
    config = json.loads((policy_dir / "config.json").read_text())
    shipped = json.loads((policy_dir / "eval.json").read_text())
    assert f"{config['task']['name']}_{config['algo']}" == name
    assert shipped["episodes"] == 200 and shipped["seed"] == 100_000
    size = sum(p.stat().st_size for p in policy_dir.rglob("*") if p.is_file())
    assert size < 2_000_000  # weights only
    assert main(["eval", str(policy_dir), "--episodes", "200", "--seed", "7", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["trained_episodes"] == shipped["trained_episodes"]
    for key in ("success_rate", "success_rate_at_0.3m", "coverage"):
        assert abs(again[key] - shipped[key]) <= 0.08, key
    assert abs(again["return_mean"] - shipped["return_mean"]) <= 0.1 * abs(shipped["return_mean"])
    assert json.loads((policy_dir / "eval.json").read_text()) == shipped  # not rewritten


def test_demo_writes_rollouts_and_videos_and_says_how_to_view(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--episodes", "16"]) == 0
    printed = capsys.readouterr().out
    assert f"mh-mujoco view {out}" in printed
    for label in ("policy", "heuristic"):
        rollout = read_rollout(out / f"{label}.rollout.npz")
        assert rollout.num_episodes == 4
        assert (out / f"{label}.mp4").stat().st_size > 10_000
    assert main(["demo", "--out", str(out)]) == 2  # never over an earlier demo
    assert "not an empty directory" in capsys.readouterr().err
    assert main(["demo", "--policy", "no_such_policy"]) == 2
    assert "bundled:" in capsys.readouterr().err
