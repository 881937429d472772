"""Hindsight subgoal transitions at the levels below the top (`Profile.hindsight_subgoals`,
`hindsight.relabel_subgoals`, `hindsight.add_hindsight_subgoals`): relabelled rows are what the
env would have observed and paid had the subgoals been those, and the option reaches level 0's
buffer only."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from training_episode import one_training_episode, small_profile

import mh_mujoco
from mh_mujoco.learn import hindsight
from mh_mujoco.learn.buffer import ReplayBuffer
from mh_mujoco.learn.hindsight import relabel_subgoals
from mh_mujoco.task import load_task


def level0_rows(task, *, top_seed, num_envs=4):
    """One episode in which level 0 acts from a fixed random stream and the top level from
    `top_seed`'s: the real robots move the same way whatever the top level does (subgoals do
    not touch the physics), against subgoals that depend on `top_seed`. Returns the env and
    level 0's (obs, reward, next_obs, subgoals) rows, concatenated over its steps."""
    env = mh_mujoco.make_env(task, num_envs=num_envs, seed=0)
    env.reset(seed=3)
    streams = {0: np.random.default_rng(11), 1: np.random.default_rng(top_seed)}
    rows = []
    while True:
        level = env.acting_level
        subgoals = env.targets(0).copy()
        step = env.step(streams[level].uniform(0, 1, (num_envs, env.num_robots, 5)))
        if step.level == 0:
            rows.append((step.obs, step.reward, step.next_obs, subgoals))
        if step.episode_end:
            return env, [np.concatenate(part) for part in zip(*rows, strict=True)]


def _team_shared(task: str, share: float):
    spec = load_task(task)
    return dataclasses.replace(
        spec, reward=dataclasses.replace(spec.reward, subgoal_team_share=share)
    )


TASKS = [
    "spread_low_nearest",
    "spread_low",
    "spread_mid_nearest_path",
    "spread_mid_matched_rays",
    # level 0's rewards mixed across robots (RewardSpec.subgoal_team_share): still linear in
    # each robot's own term, so the relabel recomputes it exactly
    pytest.param(_team_shared("spread_mid_nearest_path", 0.5), id="team_share"),
]


@pytest.mark.parametrize("task", TASKS)
def test_relabelling_with_the_segments_own_subgoals_changes_nothing(task):
    env, (obs, reward, next_obs, subgoals) = level0_rows(task, top_seed=1)
    new_obs, new_reward, new_next = relabel_subgoals(
        env, 0, obs, reward, next_obs, subgoals, subgoals
    )
    np.testing.assert_allclose(new_obs, obs, atol=1e-5)
    np.testing.assert_allclose(new_next, next_obs, atol=1e-5)
    np.testing.assert_allclose(new_reward, reward, atol=1e-5)
    assert np.abs(reward).max() > 0.1  # the rewards were not trivially zero


@pytest.mark.parametrize("task", TASKS)
def test_relabelled_rows_are_what_the_env_gives_with_those_subgoals(task):
    """The same real trajectory under two top levels: level 0's rows of the first, relabelled
    with the second's subgoals, equal the second's own rows (observation, reward and contact
    penalty); with the path view and path lengths too (spread_mid_nearest_path)."""
    env_a, (obs_a, reward_a, next_a, subgoals_a) = level0_rows(task, top_seed=1)
    _, (obs_b, reward_b, next_b, subgoals_b) = level0_rows(task, top_seed=2)
    np.testing.assert_allclose(obs_a[..., :4], obs_b[..., :4], atol=1e-6)  # the same motion
    assert not np.allclose(subgoals_a, subgoals_b, atol=1e-2)
    new_obs, new_reward, new_next = relabel_subgoals(
        env_a, 0, obs_a, reward_a, next_a, subgoals_a, subgoals_b
    )
    np.testing.assert_allclose(new_obs, obs_b, atol=1e-4)
    np.testing.assert_allclose(new_next, next_b, atol=1e-4)
    np.testing.assert_allclose(new_reward, reward_b, atol=1e-4)
    assert not np.allclose(reward_a, reward_b, atol=1e-2)


def test_only_levels_below_the_top_are_relabelled():
    env, (obs, reward, next_obs, subgoals) = level0_rows("spread_low_nearest", top_seed=1)
    with pytest.raises(ValueError, match="level must be below the top"):
        relabel_subgoals(env, 1, obs, reward, next_obs, subgoals, subgoals)


def subgoal_profile(mode):
    return small_profile(hindsight_subgoals=mode)


@pytest.mark.parametrize("task", ["spread_low_nearest", "spread_mid_nearest_path"])
def test_each_segment_is_stored_again_ending_on_its_subgoals(task):
    """With "final", level 0's buffer holds every row twice, the second time against the
    subgoals where the robots ended their segment: at a segment's last step every robot
    stands on its subgoal (distance 0, the target bonus paid). The top level's buffer and the
    update counts do not change."""
    (env, off), (_, on) = (
        one_training_episode(task, "mhddpg", subgoal_profile(mode)) for mode in ("off", "final")
    )
    assert len(on.buffers[0]) == 2 * len(off.buffers[0])
    assert len(on.buffers[1]) == len(off.buffers[1])
    assert list(on.pending) == list(off.pending)  # relabelled rows do not count toward rounds
    # each segment: its H steps of B rows as played, then the same B x H rows relabelled
    horizon, num_envs, dim = env.horizons[0], env.num_envs, env.obs_dim(0)
    count = len(on.buffers[0]) // (2 * horizon * num_envs)
    shape = (count, 2, horizon * num_envs, 3)
    played, relabelled = np.moveaxis(
        on.buffers[0].next_obs[: len(on.buffers[0])].reshape(shape + (dim,)), 1, 0
    )
    played = played.reshape(count, horizon, num_envs, 3, dim).swapaxes(1, 2)  # env-major
    relabelled = relabelled.reshape(count, num_envs, horizon, 3, dim)
    pairs = slice(4, 4 + 2 * 3)  # the subgoals' pairs: all that changes
    np.testing.assert_array_equal(relabelled[..., : pairs.start], played[..., : pairs.start])
    np.testing.assert_array_equal(relabelled[..., pairs.stop :], played[..., pairs.stop :])
    np.testing.assert_allclose(relabelled[:, :, -1, :, 4], 0.0, atol=1e-5)  # on its own subgoal
    assert (played[:, :, -1, :, 4] > 0.1).mean() > 0.5  # which the played rows mostly were not
    reward = on.buffers[0].reward[: len(on.buffers[0])].reshape(count, 2, num_envs, horizon, 3)
    bonus = env.task.reward.target_bonus
    assert bonus > 0 and (reward[:, 1, :, -1] > bonus - 0.5).mean() > 0.9  # bonus, minus contacts


def one_segment(task="spread_low_nearest", num_envs=8):
    """Level 0's first segment of an episode, as run_episode collects it: the env and the
    (obs, action, reward, next_obs, subgoals) of each of its steps."""
    env = mh_mujoco.make_env(task, num_envs=num_envs, seed=0)
    env.reset(seed=5)
    rng = np.random.default_rng(7)
    steps = []
    while len(steps) < env.horizons[0]:
        subgoals = env.targets(0).copy()
        step = env.step(rng.uniform(0, 1, (num_envs, env.num_robots, 5)))
        if step.level == 0:
            steps.append((step.obs, step.action, step.reward, step.next_obs, subgoals))
    return env, steps


class RecordingRelabel:
    """`relabel_subgoals`, with the subgoals each call was given kept for the test."""

    def __init__(self):
        self.new_subgoals = None

    def __call__(self, env, level, obs, reward, next_obs, subgoals, new_subgoals):
        self.new_subgoals = new_subgoals
        return relabel_subgoals(env, level, obs, reward, next_obs, subgoals, new_subgoals)


@pytest.mark.parametrize("strategy", ["final", "future"])
def test_relabelled_subgoals_are_where_each_robot_got_later_in_its_segment(strategy, monkeypatch):
    """ "final": every step against where the robot ended the segment. "future": step t
    against where the robot was after some step j >= t of the segment, drawn per robot;
    the last step's draw can only be the end, and the draws reach back to the first step."""
    env, steps = one_segment()
    recording = RecordingRelabel()
    monkeypatch.setattr(hindsight, "relabel_subgoals", recording)
    buffer = ReplayBuffer(1000, env.num_robots, env.obs_dim(0))
    added = hindsight.add_hindsight_subgoals(
        env, buffer, 0, steps, strategy, np.random.default_rng(0)
    )
    num_envs, count, robots = env.num_envs, len(steps), env.num_robots
    assert added == len(buffer) == num_envs * count
    reached = np.stack([step[3][..., :2] for step in steps], axis=1)  # (B, T, N, 2)
    new = recording.new_subgoals.reshape(num_envs, count, robots, 2)
    # which step's position each relabelled subgoal is (-1: none of the segment's)
    match = np.linalg.norm(new[:, :, None] - reached[:, None], axis=-1) < 1e-9  # (B, T, T, N)
    step_of = np.where(match.any(axis=2), match.argmax(axis=2), -1)  # (B, T, N)
    assert (step_of >= 0).all()
    assert (step_of >= np.arange(count)[None, :, None]).all()  # never an earlier position
    assert (step_of[:, -1] == count - 1).all()
    if strategy == "final":
        assert (step_of == count - 1).all()
    else:
        assert (step_of[:, 0] < count - 1).mean() > 0.5  # most first steps drew before the end
        assert len(np.unique(step_of[:, 0])) == count  # every later step is drawn by someone


def test_future_hindsight_subgoals_need_an_rng():
    env, steps = one_segment()
    buffer = ReplayBuffer(1000, env.num_robots, env.obs_dim(0))
    with pytest.raises(ValueError, match="needs an rng"):
        hindsight.add_hindsight_subgoals(env, buffer, 0, steps, "future", None)


def train(*args):
    return subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", "train", "spread_low_nearest", "--profile",
         "strong", "--no-progress", "--episodes", "64", *args],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (
            ["--algo", "mhddpg", "--set", "hindsight_subgoals=episode"],
            "hindsight_subgoals must be one of off, final, future, got 'episode'",
        ),
        (
            ["--algo", "maddpg", "--set", "hindsight_subgoals=final"],
            "it needs --algo mhddpg on a task with 2 or more levels",
        ),
    ],
)
def test_bad_hindsight_subgoal_settings_are_refused_in_one_line(tmp_path, args, fragment):
    result = train("--out", str(tmp_path / "run"), *args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], lines
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("strategy", ["final", "future"])
def test_a_hindsight_subgoal_run_trains_and_records_the_option(tmp_path, strategy):
    result = train(
        "--out",
        str(tmp_path / "run"),
        "--algo",
        "mhddpg",
        "--set",
        f"hindsight_subgoals={strategy}",
    )
    assert result.returncode == 0, result.stderr
    config = (tmp_path / "run" / "config.json").read_text()
    assert f'"hindsight_subgoals": "{strategy}"' in config
