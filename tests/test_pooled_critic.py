"""The pooled top-level critic (`Profile.pooled_critic`, `nets.PooledCritic`): invariant to the
order of the other robots, where the concatenated critic is not; it learns; it sits at the
levels the option names; it is refused where it cannot be built; a run with it trains,
evaluates and resumes."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from mh_mujoco.cli import main
from mh_mujoco.learn.maddpg import PROFILES, ActorCriticGroup, feature_major, update_group
from mh_mujoco.learn.mhddpg import make_learner
from mh_mujoco.learn.nets import BatchedMLP, PooledCritic
from mh_mujoco.learn.profiles import Profile, ProfileError
from mh_mujoco.learn.trainer import train
from tests.test_learn_train import tiny_config

N, D, ROWS = 4, 6, 128
STRONG = dataclasses.replace(PROFILES["strong"], hidden_units=32, batch_size=ROWS)


def group(pooled: bool, seed: int = 0) -> ActorCriticGroup:
    return ActorCriticGroup(
        num_agents=N,
        obs_dim=D,
        profile=STRONG,
        centralised=True,
        generator=torch.Generator().manual_seed(seed),
        pooled_critic=pooled,
    )


def joint(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(ROWS, N, D, generator=g), torch.rand(ROWS, N, 5, generator=g)


@pytest.mark.parametrize("pooled", [True, False])
def test_only_the_pooled_critic_ignores_the_order_of_the_other_robots(pooled):
    g = group(pooled)
    obs, action = (feature_major(x) for x in joint())
    q = g.q_values(g.critic, obs, action)  # (N, 1, R): robot i's Q
    order = [0, 3, 1, 2]  # robot 0 first, the others reordered
    reordered = g.q_values(g.critic, obs[order], action[order])
    if pooled:
        torch.testing.assert_close(reordered, q[order], rtol=1e-5, atol=1e-6)
    else:  # the own-first concatenation reads the others in a fixed order
        assert (reordered[0] - q[0]).abs().max() > 1e-3


def test_the_pooled_critic_still_tells_the_other_robots_apart_from_itself():
    g = group(True)
    obs, action = (feature_major(x) for x in joint())
    q = g.q_values(g.critic, obs, action)
    swapped = [1, 0, 2, 3]  # robot 0's own slot and one of its others exchanged
    moved = g.q_values(g.critic, obs[swapped], action[swapped])
    assert (moved[1] - q[0]).abs().max() < 1e-5  # robot 0's Q follows robot 0
    assert (moved[0] - q[0]).abs().max() > 1e-3


def test_the_pooled_critic_fits_a_target_that_depends_on_the_others():
    """Reward: minus the mean distance of the other robots' first feature to robot i's: a
    function of the set of the others, which the critic must learn to read."""
    g = group(True)
    obs, action = joint(1)
    first = obs[:, :, 0]
    others = (first.sum(1, keepdim=True) - first) / (N - 1)
    reward = -(first - others).abs()
    batch = {"obs": obs, "action": action, "reward": reward, "next_obs": obs}
    noise = torch.Generator().manual_seed(2)
    losses = [update_group(g, batch, noise)["loss/critic"] for _ in range(300)]
    assert sum(losses[-20:]) / 20 < 0.3 * sum(losses[:20]) / 20


def test_pooled_critic_names_its_levels():
    def critics(value):
        profile = dataclasses.replace(PROFILES["strong"], pooled_critic=value)
        learner = make_learner(
            "mhddpg", num_agents=3, obs_dims=[20, 14], profile=profile, generator=None
        )
        return [type(group.critic) for group in learner.groups]

    assert critics("off") == [BatchedMLP, BatchedMLP]
    assert critics("top") == [BatchedMLP, PooledCritic]
    assert critics("all") == [PooledCritic, PooledCritic]
    profile = dataclasses.replace(PROFILES["strong"], pooled_critic="top")
    flat = make_learner("maddpg", num_agents=3, obs_dims=[20], profile=profile, generator=None)
    assert isinstance(flat.groups[0].critic, PooledCritic)
    assert isinstance(flat.groups[0].critic2, PooledCritic)  # the twin too


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"pooled_critic": "sum"}, "pooled_critic must be one of off, top, all"),
        ({"pooled_critic": "top", "share_parameters": False}, "share_parameters=True"),
    ],
)
def test_bad_pooled_critic_is_a_profile_error(changes, message):
    with pytest.raises(ProfileError, match=message):
        Profile(**{**dataclasses.asdict(PROFILES["strong"]), **changes})


def test_ddpg_refuses_a_pooled_critic_in_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["train", "spread_low", "--algo", "ddpg", "--profile", "strong", "--episodes", "2"]
    code = main(argv + ["--set", "pooled_critic=top", "--out", str(out), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "DDPG's critics are local" in err[0]
    assert not out.exists()


def test_a_run_with_the_pooled_critic_trains_evaluates_and_resumes(tmp_path):
    def config(episodes, resume=False):
        return tiny_config(
            tmp_path / "run",
            episodes=episodes,
            profile="strong",
            overrides={"pooled_critic": "top"},
            resume=resume,
        )

    run_dir = train(config(8))
    stored = json.loads((run_dir / "config.json").read_text())
    assert stored["profile"]["pooled_critic"] == "top"
    assert main(["eval", str(run_dir), "--episodes", "4", "--json"]) == 0
    train(config(12, resume=True))
    lines = (run_dir / "metrics.csv").read_text().splitlines()
    assert len(lines) == 1 + 12
