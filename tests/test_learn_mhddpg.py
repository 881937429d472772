"""MH-DDPG: subgoal passing between levels, per-level buffers and learning at every level."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
import torch

import mh_mujoco
from mh_mujoco.learn import mhddpg
from mh_mujoco.learn.buffer import FIELDS as BATCH_KEYS
from mh_mujoco.learn.maddpg import PROFILES, critic_targets, feature_major, q_with_own_action
from mh_mujoco.learn.mhddpg import make_learner, make_learning_state, run_episode
from mh_mujoco.task import LevelSpec, TaskSpec

THREE_LEVELS = TaskSpec(
    name="three_levels",
    arena="low",
    num_robots=3,
    num_goals=3,
    levels=(
        LevelSpec(sensitivity=5.0, horizon=4),
        LevelSpec(sensitivity=30.0, horizon=3),
        LevelSpec(sensitivity=60.0, horizon=2),
    ),
)
TWO_LEVELS = dataclasses.replace(
    THREE_LEVELS,
    name="two_levels",
    levels=(LevelSpec(sensitivity=5.0, horizon=4), LevelSpec(sensitivity=30.0, horizon=3)),
)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny networks: threads only add overhead on a shared machine
    yield
    torch.set_num_threads(threads)


class RecordingEnv:
    """Passes everything to a HierarchyEnv and records every LevelStep."""

    def __init__(self, env):
        self.env = env
        self.steps = []

    def __getattr__(self, name):
        return getattr(self.env, name)

    def step(self, actions):
        step = self.env.step(actions)
        self.steps.append(step)
        return step


def setup(task, num_envs=4, seed=0):
    env = RecordingEnv(mh_mujoco.make_env(task, num_envs=num_envs, seed=seed))
    obs_dims = [env.obs_dim(k) for k in range(env.num_levels)]
    profile = dataclasses.replace(
        PROFILES["paper"], batch_size=16, learning_starts=16, update_every=4
    )
    learner = make_learner(
        "mhddpg",
        num_agents=env.num_robots,
        obs_dims=obs_dims,
        profile=profile,
        generator=torch.Generator().manual_seed(seed),
    )
    learning = make_learning_state(
        capacity=10_000,
        num_agents=env.num_robots,
        obs_dims=obs_dims,
        update_every=profile.update_every,
        learning_starts=profile.learning_starts,
    )
    return env, learner, learning


def train(env, learner, learning, episodes=3, seed=1):
    generator, rng = torch.Generator().manual_seed(seed), np.random.default_rng(seed)
    for episode in range(1, episodes + 1):
        run_episode(
            env,
            learner,
            seed=episode,
            explore=True,
            generator=generator,
            learning=learning,
            sample_rng=rng,
        )
        yield episode


@pytest.mark.parametrize("task", [TWO_LEVELS, THREE_LEVELS], ids=["K2", "K3"])
def test_each_level_buffer_gets_B_times_its_steps_per_episode_in_algorithm_1s_order(task):
    env, learner, learning = setup(task)
    horizons = env.horizons
    for episode in train(env, learner, learning):
        for k, buffer in enumerate(learning.buffers):
            steps_per_episode = math.prod(horizons[k:])  # H_k * H_{k+1} * ... * H_{K-1}
            assert buffer.added == episode * env.num_envs * steps_per_episode
        assert learning.env_steps == episode * env.num_envs * task.episode_steps
    # the acting order is Algorithm 1's depth-first recursion
    levels = [s.level for s in env.steps[: len(env.steps) // 3]]
    expected: list[int] = []

    def recurse(k):
        for _ in range(horizons[k]):
            expected.append(k)
            if k > 0:
                recurse(k - 1)

    recurse(task.num_levels - 1)
    assert levels == expected


def _td_error(group, targets_of, batch) -> torch.Tensor:
    """Per agent: mean squared error of `group`'s critic against the TD targets of
    `targets_of`'s target networks, `(N,)`."""
    y = critic_targets(targets_of, batch, None)
    obs, action = feature_major(batch["obs"]), feature_major(batch["action"])
    return (group.critic(group.critic_input(obs, action)) - y).pow(2).mean(dim=(1, 2))


def _actor_objective(critic_of, actor_of, batch) -> torch.Tensor:
    """Per agent: the paper's actor objective, Q of `critic_of` at `actor_of`'s deterministic
    action minus the logit regulariser (the negated actor loss), `(N,)`."""
    obs, action = feature_major(batch["obs"]), feature_major(batch["action"])
    logits = actor_of.logits(obs)
    q = q_with_own_action(critic_of, obs, action, torch.softmax(logits, dim=1))
    reg = critic_of.profile.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))
    return q.mean(dim=(1, 2)) - reg


def _buffer_batch(learner, buffer) -> dict[str, torch.Tensor]:
    """Every row of a level's buffer, as the networks see it."""
    batch = {k: torch.from_numpy(getattr(buffer, k)[: len(buffer)].copy()) for k in BATCH_KEYS}
    batch["obs"], batch["next_obs"] = (
        learner.inputs(batch["obs"]),
        learner.inputs(batch["next_obs"]),
    )
    return batch


@pytest.mark.parametrize("task", [TWO_LEVELS, THREE_LEVELS], ids=["K2", "K3"])
def test_every_level_learns(task, monkeypatch):
    """Every level's actor, critic and targets move, and each level gets better at its own
    job: its critic fits the TD targets of its own buffer far better than at the start, and in
    most of its update rounds its actor step raises the actor objective on the round's batch
    (a step the wrong way, or no step, raises it in none)."""
    env, learner, learning = setup(task)
    initial = copy.deepcopy(learner)
    rounds: dict[int, list[torch.Tensor]] = {}
    update = mhddpg.update_group

    def recording_update(group, batch, generator, draws=None):
        before = copy.deepcopy(group)
        stats = update(group, batch, generator, draws)
        with torch.no_grad():
            gain = _actor_objective(group, group, batch) - _actor_objective(group, before, batch)
        rounds.setdefault(id(group), []).append(gain)
        return stats

    monkeypatch.setattr(mhddpg, "update_group", recording_update)
    for _ in train(env, learner, learning):
        pass
    for k, (start, group) in enumerate(zip(initial.groups, learner.groups, strict=True)):
        assert learning.updates[k] > 0
        for net in ("actor", "critic", "target_actor", "target_critic"):
            for name, param in getattr(group, net).named_parameters():
                unchanged = torch.equal(param, getattr(start, net).get_parameter(name))
                assert not unchanged, f"level {k} {net}.{name} did not change"
        with torch.no_grad():
            batch = _buffer_batch(learner, learning.buffers[k])
            before, after = _td_error(start, start, batch), _td_error(group, group, batch)
        assert (after < 0.5 * before).all(), f"level {k} TD error {before} -> {after}"
        gains = rounds.get(id(group), [])
        assert len(gains) == learning.updates[k], f"level {k}: {len(gains)} rounds recorded"
        improved = (torch.stack(gains) > 0).float().mean().item()
        assert improved > 0.5, f"level {k}: the actor step improved {improved:.0%} of rounds"


def subgoal_seen(obs: np.ndarray) -> np.ndarray:
    """Own subgoal position from a lower level's observation: position + polar(own target)."""
    distance, angle = obs[..., 4], obs[..., 5]
    return obs[..., :2] + np.stack((distance * np.cos(angle), distance * np.sin(angle)), -1)


def test_next_abstract_state_of_level_k_is_the_subgoal_of_level_k_minus_1():
    env, learner, _ = setup(THREE_LEVELS)
    run_episode(env, learner, seed=0, explore=True, generator=torch.Generator().manual_seed(0))
    checked = 0
    for index, step in enumerate(env.steps):
        if step.level == 0:
            continue
        goal = step.next_obs[..., :2]  # (B, N, 2) the abstract robots' next positions
        segment = []
        for later in env.steps[index + 1 :]:  # the H_{k-1} steps of level k-1 under this step
            if later.level >= step.level:
                break
            if later.level == step.level - 1:
                segment.append(later)
        assert len(segment) == env.horizons[step.level - 1]
        for child in segment:
            np.testing.assert_allclose(subgoal_seen(child.obs), goal, atol=1e-4)
        checked += 1
    assert checked == 2 + 2 * 3


def test_upper_levels_follow_their_own_update_schedule():
    """update_every_upper: level k > 0 runs one update round per that many of its transitions."""
    env = mh_mujoco.make_env(TWO_LEVELS, num_envs=4, seed=0)
    obs_dims = [env.obs_dim(k) for k in range(env.num_levels)]
    profile = dataclasses.replace(
        PROFILES["paper"], batch_size=8, learning_starts=8, update_every=8, update_every_upper=2
    )
    learner = make_learner(
        "mhddpg",
        num_agents=env.num_robots,
        obs_dims=obs_dims,
        profile=profile,
        generator=torch.Generator().manual_seed(0),
    )
    learning = make_learning_state(
        capacity=1000,
        num_agents=env.num_robots,
        obs_dims=obs_dims,
        update_every=profile.update_every,
        learning_starts=profile.learning_starts,
    )
    generator, rng = torch.Generator().manual_seed(1), np.random.default_rng(1)
    for episode in range(3):
        run_episode(
            env,
            learner,
            seed=episode,
            explore=True,
            generator=generator,
            learning=learning,
            sample_rng=rng,
        )
    # level 0: 3 episodes x 4 envs x 12 steps = 144 transitions; updates start at its 2nd
    # batched step (8 rows), the 4 of the 1st stay pending (4 % 8): 144 / 8 rounds. Level 1: 36
    # transitions, the 1st step's 4 are dropped (4 % 2 = 0): (36 - 4) / 2 rounds.
    assert learning.updates == [144 // 8, (36 - 4) // 2]


def test_cartesian_features_append_the_offsets_of_every_polar_pair():
    from mh_mujoco.learn.nets import cartesian_dim, cartesian_features

    env = mh_mujoco.make_env(TWO_LEVELS, num_envs=2, seed=0)
    env.reset(seed=0)
    obs = torch.from_numpy(env.observe(1))  # (B, N, D) top level: goals, then other robots
    features = cartesian_features(obs)
    assert features.shape[-1] == cartesian_dim(obs.shape[-1])
    torch.testing.assert_close(features[..., : obs.shape[-1]], obs)
    offsets = features[..., obs.shape[-1] :].unflatten(-1, (-1, 2)).numpy()
    positions = env.level_state(1)[0]
    goal_offsets = env.goals[:, None] - positions[:, :, None]  # (B, N, M, 2)
    np.testing.assert_allclose(offsets[:, :, : env.num_goals], goal_offsets, atol=1e-5)
