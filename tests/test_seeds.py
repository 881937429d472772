"""Seeds stacked in one learner (`train --seeds`, `learn.seeds`): each seed learns as its lone
run, up to float rounding; the run dirs are lone run dirs; resume and refusals."""

from __future__ import annotations

import copy
import csv
import dataclasses
import json

import pytest
import torch

from mh_mujoco.cli import main
from mh_mujoco.learn.maddpg import (
    PROFILES,
    ActorCriticGroup,
    update_draws,
    update_group,
    update_seeds,
)
from mh_mujoco.learn.nets import BatchedMLP
from mh_mujoco.learn.rundir import latest_checkpoint, load_checkpoint
from mh_mujoco.learn.seeds import seed_group, stack_groups
from mh_mujoco.learn.trainer import train
from tests.test_learn_train import tiny_config

N, D, ROWS = 3, 10, 64
GROUPS = {  # (profile, shared, centralised, pooled): MADDPG's, the strong shared one, DDPG's
    "paper centralised": ("paper", False, True, False),
    "strong shared": ("strong", True, True, False),
    "strong local": ("strong", False, False, False),
    "strong pooled": ("strong", True, True, True),
}


def groups(name, seeds=3):
    profile_name, shared, centralised, pooled = GROUPS[name]
    profile = dataclasses.replace(PROFILES[profile_name], share_parameters=shared)
    return [
        ActorCriticGroup(
            num_agents=N,
            obs_dim=D,
            profile=profile,
            centralised=centralised,
            generator=torch.Generator().manual_seed(seed),
            pooled_critic=pooled,
        )
        for seed in range(seeds)
    ]


def batch(generator):
    def draw(*shape):
        return torch.randn(*shape, generator=generator)

    return {
        "obs": draw(ROWS, N, D),
        "action": torch.rand(ROWS, N, 5, generator=generator),
        "reward": draw(ROWS, N),
        "next_obs": draw(ROWS, N, D),
    }


def assert_same_state(a: ActorCriticGroup, b: ActorCriticGroup, **tolerance):
    for key, value in a.state_dict().items():
        torch.testing.assert_close(b.state_dict()[key], value, **tolerance, msg=key)
    for name in ("actor_optimizer", "critic_optimizer"):
        mine, theirs = (
            getattr(a, name).state_dict()["state"],
            getattr(b, name).state_dict()["state"],
        )
        assert mine.keys() == theirs.keys(), name
        for index, moments in mine.items():
            assert float(moments["step"]) == float(theirs[index]["step"])
            for key in ("exp_avg", "exp_avg_sq"):
                torch.testing.assert_close(theirs[index][key], moments[key], **tolerance)


@pytest.mark.parametrize("name", list(GROUPS))
def test_stacking_and_unstacking_keep_every_seed_exactly(name):
    lone = groups(name)
    data = torch.Generator().manual_seed(7)
    for group in lone[:2]:  # two seeds with optimiser states and delay counts, one fresh
        for _ in range(3):
            update_group(group, batch(data), torch.Generator().manual_seed(1))
    stacked = stack_groups(lone)
    assert stacked.seeds == 3 and stacked.actor.members == 3 * lone[0].actor.members
    for seed, group in enumerate(lone):
        assert_same_state(group, seed_group(stacked, seed), rtol=0, atol=0)


@pytest.mark.parametrize("name", list(GROUPS))
def test_a_stacked_round_is_each_seeds_lone_round(name):
    """Each seed's minibatch and draws from its own streams; seed 1 starts two rounds late
    (its buffer short of learning_starts), so its Adam counts its own steps."""
    lone = groups(name)
    stacked = stack_groups(copy.deepcopy(lone))
    lone_noise = [torch.Generator().manual_seed(10 + s) for s in range(3)]
    stacked_noise = [torch.Generator().manual_seed(10 + s) for s in range(3)]
    data = torch.Generator().manual_seed(3)
    for round_index in range(4):
        batches = [batch(data) for _ in range(3)]
        active = [True, round_index >= 2, True]
        expected = []
        for seed, group in enumerate(lone):
            if active[seed]:
                draws = update_draws(group, ROWS, lone_noise[seed])
                expected.append(update_group(group, batches[seed], None, draws))
            else:
                expected.append({})
        draws = update_draws(stacked, ROWS, stacked_noise, active=active)
        stacked_batch = {key: torch.stack([b[key] for b in batches]) for key in batches[0]}
        got = update_seeds(stacked, stacked_batch, draws, active)
        for mine, theirs in zip(expected, got, strict=True):
            assert mine.keys() == theirs.keys()
            for key, value in mine.items():
                assert theirs[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
        if round_index == 0:  # one round: the same weights up to float rounding
            for seed, group in enumerate(lone):
                assert_same_state(group, seed_group(stacked, seed), rtol=1e-4, atol=1e-5)
    for seed, group in enumerate(lone):  # Adam's steps of near-zero gradients may flip sign
        back = seed_group(stacked, seed)
        assert_same_state(group, back, rtol=1e-2, atol=4 * group.profile.lr)
    steps = [
        seed_group(stacked, s).critic_optimizer.state_dict()["state"][0]["step"] for s in (0, 1)
    ]
    assert [float(s) for s in steps] == [4.0, 2.0]
    # the random streams advanced as the lone runs' did (seed 1 drew nothing while it waited)
    for mine, theirs in zip(lone_noise, stacked_noise, strict=True):
        assert torch.equal(mine.get_state(), theirs.get_state())


def metrics(run_dir):
    with (run_dir / "metrics.csv").open() as handle:
        return list(csv.DictReader(handle))


@pytest.mark.parametrize("profile", ["paper", "strong"])
def test_seeds_trained_together_are_their_lone_runs(tmp_path, profile):
    batched = train(tiny_config(tmp_path / "batched", episodes=8, profile=profile, seeds=(3, 5)))
    assert batched == [tmp_path / "batched" / "s3", tmp_path / "batched" / "s5"]
    for seed, run_dir in zip((3, 5), batched, strict=True):
        lone = train(tiny_config(tmp_path / f"lone{seed}", episodes=8, profile=profile, seed=seed))
        config, lone_config = (json.loads((d / "config.json").read_text()) for d in (run_dir, lone))
        assert config.pop("seeds_batched") == [3, 5]
        assert {k: v for k, v in config.items() if k != "versions"} == {
            k: v for k, v in lone_config.items() if k != "versions"
        }
        mine, theirs = metrics(run_dir), metrics(lone)
        assert [r["episode"] for r in mine] == [r["episode"] for r in theirs]
        assert [r["env_steps"] for r in mine] == [r["env_steps"] for r in theirs]
        # the first round's episodes (updates begin inside it): the same outcomes
        for key in ("success", "coverage", "collisions"):
            assert [r[key] for r in mine[:4]] == [r[key] for r in theirs[:4]], key
        for r, m in zip(theirs, mine, strict=True):
            assert float(m["return"]) == pytest.approx(float(r["return"]), rel=1e-3, abs=1e-3)
        a, b = (load_checkpoint(latest_checkpoint(d / "checkpoints")) for d in (lone, run_dir))
        assert a["counters"] == b["counters"] and a["counters"]["updates"][0] > 0
        assert a["learner"]["model"].keys() == b["learner"]["model"].keys()
        for key, value in a["learner"]["model"].items():
            torch.testing.assert_close(b["learner"]["model"][key], value, rtol=1e-2, atol=1e-2)
        assert torch.equal(a["rng"]["noise"], b["rng"]["noise"])
        assert a["rng"]["sample"] == b["rng"]["sample"]


def test_seeds_resume_from_the_checkpoint_they_share(tmp_path):
    out = tmp_path / "batched"
    straight = train(tiny_config(tmp_path / "straight", episodes=12, seeds=(0, 1)))
    train(tiny_config(out, episodes=8, seeds=(0, 1), checkpoint_every=4))
    # a kill between the seeds' writes: seed 1 has a checkpoint seed 0 lacks
    latest_checkpoint(out / "s0" / "checkpoints").unlink()
    resumed = train(tiny_config(out, episodes=12, seeds=(0, 1), resume=True))
    for a, b in zip(straight, resumed, strict=True):
        assert [r["episode"] for r in metrics(b)] == [str(e) for e in range(1, 13)]
        commands = (b / "commands.jsonl").read_text().splitlines()
        assert json.loads(commands[-1])["from_episodes"] == 4
        x, y = (load_checkpoint(latest_checkpoint(d / "checkpoints")) for d in (a, b))
        assert x["counters"] == y["counters"]


def test_a_seed_of_a_batched_run_evaluates_and_resumes_alone(tmp_path):
    run_dirs = train(tiny_config(tmp_path / "b", episodes=4, seeds=(0, 2)))
    assert main(["eval", str(run_dirs[1]), "--episodes", "4", "--json"]) == 0
    lone = train(tiny_config(run_dirs[1], episodes=8, seed=2, resume=True))
    assert len(metrics(lone)) == 8


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seeds", "0,x"], "expected a seed"),
        (["--seeds", "1,1"], "different seeds"),
        (["--seeds", "0,1", "--seed", "4"], "not both"),
    ],
)
def test_bad_seeds_exit_2_with_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    args = ["train", "spread_low", "--algo", "ddpg", "--episodes", "2", "--out", str(out)]
    try:
        code = main(args + argv)
    except SystemExit as exc:  # argparse's errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def test_an_existing_seed_dir_refuses_the_batch_and_writes_nothing(tmp_path):
    out = tmp_path / "b"
    (out / "s1").mkdir(parents=True)
    (out / "s1" / "keep.txt").write_text("mine")
    with pytest.raises(Exception, match="already exists"):
        train(tiny_config(out, episodes=4, seeds=(0, 1)))
    assert sorted(p.name for p in out.iterdir()) == ["s1"]
    assert (out / "s1" / "keep.txt").read_text() == "mine"


def test_bfloat16_hidden_layers_keep_float32_outputs_and_weights():
    net = BatchedMLP(3, 12, 2, 32, 2, generator=torch.Generator().manual_seed(0))
    low = copy.deepcopy(net)
    low.hidden_dtype = torch.bfloat16
    x = torch.randn(3, 12, 50)
    exact, rounded = net(x), low(x)
    assert rounded.dtype == torch.float32
    torch.testing.assert_close(rounded, exact, rtol=0.05, atol=0.02)
    rounded.square().sum().backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in low.parameters())
