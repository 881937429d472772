"""The batched TorchRL env against TorchRL's own checker, and its lockstep episodes."""

import numpy as np
import pytest
import torch

pytest.importorskip("torchrl")
from torchrl.envs.utils import check_env_specs  # noqa: E402

import mh_mujoco  # noqa: E402
from mh_mujoco.evaluate import run_episodes  # noqa: E402
from mh_mujoco.policies import HeuristicPolicy  # noqa: E402


@pytest.mark.parametrize(
    ("task", "continuous"), [("spread_low", True), ("spread_mid", False), ("warehouse", True)]
)
def test_check_env_specs(task, continuous):
    env = mh_mujoco.torchrl_env(task, num_envs=4, seed=0, continuous_actions=continuous)
    check_env_specs(env, seed=0)
    n = env.num_robots
    assert env.batch_size == torch.Size([4]) and env.group_map == {
        "agents": [f"robot_{i}" for i in range(n)]
    }
    assert env.observation_spec["agents", "observation"].shape == (4, n, env.env.obs_dim(0))
    assert env.observation_spec["state"].shape == (4, 4 * n + 2 * env.env.num_goals)


def test_lockstep_episodes_end_together_with_the_episode_figures():
    env = mh_mujoco.torchrl_env("spread_low", num_envs=3, seed=1, max_steps=6)
    rollout = env.rollout(14, break_when_any_done=False)  # auto-resets after steps 6 and 12
    done = rollout["next", "done"][..., 0]
    assert done.all(0).tolist() == [t in (5, 11) for t in range(14)]
    assert done.any(0).tolist() == done.all(0).tolist()
    assert not rollout["next", "terminated"].any()
    assert torch.equal(rollout["next", "truncated"], rollout["next", "done"])
    assert rollout["agents", "observation"].shape == (3, 14, 3, 14)
    assert set(rollout["next"].keys()) >= {"success", "coverage", "worst_goal_distance", "state"}
    # the step after an episode's end starts from a reset: robots at rest
    velocities = rollout["agents", "observation"][..., 2:4]
    assert velocities[:, 6].abs().max() == 0 and velocities[:, 5].abs().max() > 0
    with pytest.raises(RuntimeError, match="lockstep"):
        env.reset(env.reset().set("_reset", torch.tensor([[True], [False], [True]])))


def test_seeding_and_figures_match_the_batched_env():
    """Same seed, same scripted actions: the TorchRL env reports the batched env's episodes."""
    b, seed = 4, 100
    reference = mh_mujoco.make_env("spread_low", num_envs=b, seed=0, flat=True)
    expected = run_episodes(reference, HeuristicPolicy(reference), b, seed)
    env = mh_mujoco.torchrl_env("spread_low", num_envs=b, seed=0)
    policy = HeuristicPolicy(env.env)

    def act(td):
        if td["agents", "observation"][..., 2:4].abs().max() == 0:  # just reset
            policy.reset(env.env)
        return td.set(("agents", "action"), torch.from_numpy(policy.act(env.env)).float())

    env.set_seed(seed, static_seed=True)  # used by the rollout's reset
    final = env.rollout(env.max_steps, policy=act)[:, -1]["next"]
    assert final["done"].all()
    for key in ("success", "coverage", "worst_goal_distance"):  # float32 actions: within 10 um
        np.testing.assert_allclose(final[key][:, 0].numpy(), expected[key], atol=1e-5)
    assert expected["success"].mean() > 0  # the heuristic covers goals: a real comparison


def test_bad_input_and_render():
    with pytest.raises(ValueError, match="num_envs"):
        mh_mujoco.torchrl_env("spread_low", num_envs=0)
    with pytest.raises(ValueError, match="spread_low"):
        mh_mujoco.torchrl_env("no_such_task")
    env = mh_mujoco.torchrl_env("spread_low", num_envs=2, seed=0)
    env.reset()
    frame = env.render(env_index=1, width=64, height=48)
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()
