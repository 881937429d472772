"""The batched TorchRL env against TorchRL's own checker, and its lockstep episodes: the rewards
it hands out are the batched env's own, its time limit is a truncation (never a termination),
and its seeds give the same episodes again (and different seeds different ones)."""

import numpy as np
import pytest
import torch
from conftest import require_extra

require_extra("torchrl", "pip install 'mh_mujoco[torchrl]'")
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
    assert rollout.device == torch.device("cpu") and rollout["next"].device == torch.device("cpu")


def coverage_term(state: torch.Tensor, n: int) -> torch.Tensor:
    """(..., ) the coverage goal term -sum_j min_i d(robot_i, goal_j) read off `state`
    (..., 4 N + 2 M): what a robot's reward is on spread_low, contact penalties aside."""
    robots = state[..., : 4 * n].unflatten(-1, (n, 4))[..., :2]
    goals = state[..., 4 * n :].unflatten(-1, (-1, 2))
    distances = (robots[..., :, None, :] - goals[..., None, :, :]).norm(dim=-1)
    return -distances.min(-2).values.sum(-1)


def test_a_partial_reset_restarts_the_masked_environments_alone():
    """A `_reset` mask restarts those environments (new spawns and goals, at rest, their
    clock at 0) while the others go on; each episode then ends at its own step T, the rewards
    are paid against each environment's own goals, and TorchRL's auto-reset resets only the
    environments that are done."""
    b, n, t = 3, 3, 6
    env = mh_mujoco.torchrl_env("spread_low", num_envs=b, seed=2, max_steps=t)
    policy = random_policy(n, 0)
    td = env.reset()
    for _ in range(3):
        td = env.step(policy(td))["next"]
    before = td.clone()
    mask = torch.tensor([[True], [False], [True]])
    after = env.reset(td.clone().set("_reset", mask))
    assert not after["done"].any()
    obs, old_obs = after["agents", "observation"], before["agents", "observation"]
    assert torch.equal(obs[1], old_obs[1]) and torch.equal(after["state"][1], before["state"][1])
    for i in (0, 2):  # at rest, elsewhere, with other goals
        assert (
            obs[i, :, 2:4].abs().max() == 0
            and (obs[i, :, :2] - old_obs[i, :, :2]).abs().max() > 0.01
        )
        assert (after["state"][i, 4 * n :] - before["state"][i, 4 * n :]).abs().max() > 0.01
    # three more steps: environment 1 reaches its step 6, the restarted ones their step 3
    rollout = env.rollout(3, policy=policy, auto_reset=False, tensordict=after)
    assert rollout["next", "done"][:, -1, 0].tolist() == [False, True, False]
    assert torch.equal(rollout["next", "truncated"], rollout["next", "done"])
    with pytest.raises(RuntimeError, match=r"environments \[1\] ended their episode at step 6"):
        env.step(policy(rollout[:, -1]["next"].clone()))
    # TorchRL's auto-reset restarts environment 1 alone; 0 and 2 end 3 steps later
    rollout = env.rollout(
        6,
        policy=policy,
        auto_reset=False,
        tensordict=env.reset(
            rollout[:, -1]["next"].clone().set("_reset", torch.tensor([[False], [True], [False]]))
        ),
        break_when_any_done=False,
    )
    done = rollout["next", "done"][..., 0]
    assert done[:, :3].nonzero().tolist() == [[0, 2], [2, 2]]
    assert not done[1, :5].any() and done[1, 5]
    assert not rollout["next", "terminated"].any()
    # every reward (the restarted environments' too) is the coverage term of that
    # environment's own robots and goals, up to whole contact penalties
    term = coverage_term(rollout["next", "state"], n)
    penalty = rollout["next", "agents", "reward"][..., 0] - term[..., None]
    assert (penalty - penalty.round()).abs().max() < 1e-4 and penalty.max() < 1e-4


def test_the_same_seed_gives_the_same_partial_resets():
    def run(seed):
        env = mh_mujoco.torchrl_env("spread_low", num_envs=2, seed=seed, max_steps=4)
        td, policy, states = env.reset(), random_policy(3, 0), []
        for step in range(10):
            td = env.step(policy(td))["next"]
            states.append(td["state"])
            mask = td["done"] | torch.tensor([[step == 1], [False]])
            td = env.reset(td.clone().set("_reset", mask)) if mask.any() else td
            states.append(td["state"])
        return torch.stack(states)

    assert torch.equal(run(7), run(7))
    assert not torch.allclose(run(7), run(8))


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


def random_policy(num_robots: int, seed: int):
    """A TorchRL policy of uniform random actions from its own Generator (the same `seed`: the
    same actions), recording each (B, N, 5) action it hands out in `.actions`."""
    generator = torch.Generator().manual_seed(seed)

    def act(td):
        action = torch.rand((td.batch_size[0], num_robots, 5), generator=generator)
        act.actions.append(action.numpy())
        return td.set(("agents", "action"), action)

    act.actions = []
    return act


@pytest.mark.parametrize("task", ["spread_low", "spread_mid_matched"])
def test_rewards_are_the_batched_envs_own(task):
    """Random actions (collisions, so the contact penalty too) over two episodes: every
    agent's reward at every step is the one the batched env pays for the same actions from
    the same seed, and the episodes end where the batched env's do."""
    b, seed = 3, 11
    env = mh_mujoco.torchrl_env(task, num_envs=b, seed=0)
    policy = random_policy(env.num_robots, 0)
    env.set_seed(seed, static_seed=True)
    steps = 2 * env.max_steps
    rollout = env.rollout(steps, policy=policy, break_when_any_done=False)
    rewards = rollout["next", "agents", "reward"][..., 0].numpy()  # (B, T, N)
    reference = mh_mujoco.make_env(task, num_envs=b, seed=0, flat=True)
    reference.reset(seed=seed)
    expected, ends = [], []
    for action in policy.actions:
        step = reference.step(action)
        expected.append(step.reward)
        ends.append(step.episode_end)
        if step.episode_end:  # the TorchRL env's auto-reset draws from the same Generator
            reference.reset()
    np.testing.assert_allclose(rewards, np.stack(expected, axis=1), rtol=1e-6, atol=1e-6)
    assert rollout["next", "done"][..., 0].all(0).tolist() == ends
    assert np.abs(rewards).min() > 0 and np.ptp(rewards) > 0.1  # not constant, not zero


def test_the_time_limit_truncates_and_never_terminates():
    """The heuristic puts robots on their goals well before step T; the episode still runs to
    T, where it is truncated (done) and not terminated; no earlier step is done at all."""
    b = 4
    env = mh_mujoco.torchrl_env("spread_low", num_envs=b, seed=3)
    policy = HeuristicPolicy(env.env)

    def act(td):
        if td["agents", "observation"][..., 2:4].abs().max() == 0:  # just reset
            policy.reset(env.env)
        return td.set(("agents", "action"), torch.from_numpy(policy.act(env.env)).float())

    rollout = env.rollout(env.max_steps, policy=act)
    nxt = rollout["next"]
    assert rollout.batch_size == (b, env.max_steps)  # not cut short by a done
    last = [t == env.max_steps - 1 for t in range(env.max_steps)]
    for key in ("done", "truncated"):
        assert nxt[key][..., 0].all(0).tolist() == last and nxt[key][..., 0].any(0).tolist() == last
    assert not nxt["terminated"].any()
    on_goals = nxt["success"][..., 0] == 1.0  # (B, T): every goal covered
    assert on_goals[:, : env.max_steps - 5].any(1).all()  # in every env, 5+ steps before T


def episodes(seed: int, *, set_seed: int | None = None, b: int = 3):
    """Two episodes' observations and rewards of torchrl_env(seed=seed) (re-seeded with
    `set_seed` when given) under the same random actions."""
    env = mh_mujoco.torchrl_env("spread_mid", num_envs=b, seed=seed)
    if set_seed is not None:
        env.set_seed(set_seed, static_seed=True)
    rollout = env.rollout(
        2 * env.max_steps, policy=random_policy(env.num_robots, 0), break_when_any_done=False
    )
    return rollout["agents", "observation"].numpy(), rollout["next", "agents", "reward"].numpy()


def test_the_same_seed_gives_the_same_episodes_and_other_seeds_others():
    obs, reward = episodes(5)
    again_obs, again_reward = episodes(5)
    np.testing.assert_array_equal(again_obs, obs)
    np.testing.assert_array_equal(again_reward, reward)
    other_obs, other_reward = episodes(6)
    start = obs[:, 0, :, :2]  # (B, N, 2) the spawn positions
    assert np.abs(other_obs[:, 0, :, :2] - start).min(axis=-1).max() > 0.01
    assert not np.allclose(other_reward, reward)
    # set_seed re-seeds the Generator whatever the constructor's seed was
    reseeded_obs, _ = episodes(123, set_seed=5)
    np.testing.assert_array_equal(reseeded_obs, episodes(77, set_seed=5)[0])
    assert not np.allclose(reseeded_obs[:, 0], episodes(77, set_seed=8)[0][:, 0])
    # the B environments of one batch, and its two episodes, draw distinct spawns
    assert np.abs(start[0] - start[1]).max() > 0.01
    second = obs[:, obs.shape[1] // 2, :, :2]  # after the auto-reset at step T
    assert np.abs(obs[:, obs.shape[1] // 2 - 1, :, 2:4]).max() > 0  # moving before it
    assert np.abs(obs[:, obs.shape[1] // 2, :, 2:4]).max() == 0  # at rest: a reset
    assert np.abs(second - start).min(axis=-1).max() > 0.01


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


def test_restart_is_for_one_level_envs_and_takes_valid_indices():
    env = mh_mujoco.make_env("spread_low", num_envs=2, seed=0)  # K = 2: lockstep levels
    env.reset()
    with pytest.raises(ValueError, match="one-level env"):
        env.restart([0])
    flat = mh_mujoco.make_env("spread_low", num_envs=2, seed=0, flat=True)
    with pytest.raises(RuntimeError, match="reset"):
        flat.restart([0])
    flat.reset()
    with pytest.raises(ValueError, match=r"indices in \[0, 1\]"):
        flat.restart([2])
    goals = flat.goals.copy()
    flat.restart([1])
    assert np.array_equal(flat.goals[0], goals[0]) and not np.allclose(flat.goals[1], goals[1])


@pytest.mark.parametrize("task", ["spread_low", "spread_mid_sensing"])
def test_cartesian_features_append_the_offsets_of_the_polar_pairs(task):
    """`cartesian_features=True` widens the observation by one (dx, dy) per (distance, angle)
    pair (range readings aside): its first D values are the default observation, byte for byte,
    the rest are `nets.cartesian_features` of it; by default the observation is the batched
    env's own, byte for byte, for the same actions from the same seed."""
    from mh_mujoco.learn.nets import cartesian_dim, cartesian_features

    b, seed = 3, 9
    plain = mh_mujoco.torchrl_env(task, num_envs=b, seed=seed)
    wide = mh_mujoco.torchrl_env(task, num_envs=b, seed=seed, cartesian_features=True)
    check_env_specs(mh_mujoco.torchrl_env(task, num_envs=b, seed=0, cartesian_features=True))
    n, d, rays = plain.num_robots, plain.env.obs_dim(0), plain.rays
    assert (rays > 0) == task.endswith("sensing") and not plain.cartesian_features
    assert plain.observation_spec["agents", "observation"].shape == (b, n, d)
    width = wide.observation_spec["agents", "observation"].shape[-1]
    assert width == cartesian_dim(d, rays) == d + (d - 4 - rays)
    rollouts = [env.rollout(env.max_steps, policy=random_policy(n, 1)) for env in (plain, wide)]
    for key in (("agents", "observation"), ("next", "agents", "observation")):
        polar, features = rollouts[0][key], rollouts[1][key]
        assert polar.shape[-1] == d and features.shape[-1] == width
        assert polar.dtype == features.dtype == torch.float32
        assert polar.numpy().tobytes() == features[..., :d].contiguous().numpy().tobytes()
        assert torch.equal(features, cartesian_features(polar, rays))
    # the default observation is the batched env's own
    reference = mh_mujoco.make_env(task, num_envs=b, seed=seed, flat=True)
    expected = [reference.reset(seed=seed)]
    for action in rollouts[0]["agents", "action"].unbind(1):
        expected.append(reference.step(action.numpy()).next_obs)
    expected = np.stack(expected, axis=1)  # (B, T + 1, N, D)
    observed = rollouts[0]["agents", "observation"].numpy()
    assert observed.tobytes() == expected[:, :-1].astype(np.float32).tobytes()
    final = rollouts[0]["next", "agents", "observation"].numpy()
    assert final.tobytes() == expected[:, 1:].astype(np.float32).tobytes()
    if task == "spread_low":  # (dx, dy) to goal j is the goal's offset from the robot
        state = rollouts[1]["next", "state"]
        robots = state[..., : 4 * n].unflatten(-1, (n, 4))[..., :2]  # (B, T, N, 2)
        goals = state[..., 4 * n :].unflatten(-1, (-1, 2))  # (B, T, M, 2)
        m = goals.shape[-2]
        offsets = rollouts[1]["next", "agents", "observation"][..., d : d + 2 * m]
        offsets = offsets.unflatten(-1, (m, 2))  # (B, T, N, M, 2)
        torch.testing.assert_close(
            offsets, goals[..., None, :, :] - robots[..., :, None, :], atol=1e-5, rtol=0
        )


def test_cartesian_features_must_be_a_bool():
    with pytest.raises(ValueError, match="cartesian_features must be True or False, got 'yes'"):
        mh_mujoco.torchrl_env("spread_low", num_envs=1, cartesian_features="yes")
