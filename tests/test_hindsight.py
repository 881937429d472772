"""Hindsight goal transitions (`Profile.hindsight_goals`, `hindsight.relabel_goals`,
`hindsight.add_hindsight_goals`): relabelled rows are what the env would have observed and paid
with those goals, and the option reaches the top level's buffer only."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from training_episode import one_training_episode, small_profile

import mh_mujoco
from mh_mujoco.learn import hindsight
from mh_mujoco.learn.buffer import ReplayBuffer
from mh_mujoco.learn.hindsight import add_hindsight_goals, relabel_goals
from mh_mujoco.learn.rundir import latest_checkpoint, load_checkpoint


def top_transitions(task, *, flat=False, num_envs=8, seed=1, goals=None):
    """One episode of random actions; the top level's (obs, action, reward, next_obs) steps.
    `goals`: (B, M, 2) to place instead of the sampled ones."""
    env = mh_mujoco.make_env(task, num_envs=num_envs, seed=0, flat=flat)
    env.reset(seed=seed)
    if goals is not None:  # as if these had been sampled (observations are recomputed)
        env.goals = goals
        env.real.reset(np.arange(num_envs), env.real.positions(), goals, None)
        if env._paths is not None:  # path lengths to these goals
            env._paths.set_goals(goals)
        env._cached_obs = None
    rng = np.random.default_rng(seed)
    top, steps = env.num_levels - 1, []
    while True:
        step = env.step(rng.uniform(0, 1, (num_envs, env.num_robots, 5)))
        if step.level == top:
            steps.append((step.obs, step.action, step.reward, step.next_obs))
        if step.episode_end:
            return env, steps


def flat_rows(steps):
    return (np.concatenate(part) for part in zip(*steps, strict=True))


def path_task(name, **reward):
    """`name` with the path goal view and path-length goal distances (by default)."""
    task = mh_mujoco.task.load_task(name)
    reward = {"goal_distance": "geodesic", **reward}
    return dataclasses.replace(
        task, goal_view="path", reward=dataclasses.replace(task.reward, **reward)
    )


@pytest.mark.parametrize(
    ("task", "flat"),
    [("spread_low_nearest", False), ("spread_low_nearest", True), ("spread_mid_matched", False),
     ("spread_low", False), ("spread_mid_matched_rays", False),
     ("path:spread_high_nearest_rays", True), ("path:spread_high_nearest_rays", False)],
)  # fmt: skip
def test_relabelling_with_the_episodes_own_goals_changes_nothing(task, flat):
    if task.startswith("path:"):
        task = path_task(task[5:])
    env, steps = top_transitions(task, flat=flat)
    obs, _, reward, next_obs = flat_rows(steps)
    goals = np.repeat(env.goals[None], len(steps), axis=0).reshape(-1, env.num_goals, 2)
    new_obs, new_reward, new_next = relabel_goals(env, obs, reward, next_obs, goals, goals)
    np.testing.assert_allclose(new_obs, obs, atol=1e-5)
    np.testing.assert_allclose(new_next, next_obs, atol=1e-5)
    np.testing.assert_allclose(new_reward, reward, atol=1e-5)
    assert np.abs(reward).max() > 0.1  # the rewards were not trivially zero


@pytest.mark.parametrize(("flat", "path"), [(False, False), (True, False), (True, True)])
def test_relabelled_rows_are_what_the_env_gives_with_those_goals(flat, path):
    """Two episodes with the same actions: one against goals A, one against goals B. The first
    episode's rows relabelled with B equal the second's (the env's own observation and reward,
    contact penalty included), wherever the robots' paths do not depend on the goals; also
    with path lengths and the path view (`path`), on the arena where they differ most."""
    task = path_task("spread_high_nearest_rays") if path else "spread_low_nearest"
    env, _ = top_transitions(task, flat=flat, seed=3)
    other = np.random.default_rng(7).permutation(env.goals, axis=1)[:, ::-1] + 0.05
    env_a, steps_a = top_transitions(task, flat=flat, seed=3, goals=env.goals.copy())
    env_b, steps_b = top_transitions(task, flat=flat, seed=3, goals=other)
    obs_a, _, reward_a, next_a = flat_rows(steps_a)
    obs_b, _, reward_b, next_b = flat_rows(steps_b)
    np.testing.assert_allclose(obs_a[..., :4], obs_b[..., :4], atol=1e-5)  # the same paths
    count = len(steps_a)
    goals_a = np.repeat(env_a.goals[None], count, axis=0).reshape(-1, env.num_goals, 2)
    goals_b = np.repeat(other[None], count, axis=0).reshape(-1, env.num_goals, 2)
    new_obs, new_reward, new_next = relabel_goals(env_a, obs_a, reward_a, next_a, goals_a, goals_b)
    np.testing.assert_allclose(new_obs, obs_b, atol=1e-4)
    np.testing.assert_allclose(new_next, next_b, atol=1e-4)
    np.testing.assert_allclose(new_reward, reward_b, atol=1e-4)
    assert not np.allclose(reward_a, reward_b, atol=1e-2)


def test_final_goals_make_the_last_step_a_success_and_keep_only_spread_out_ends():
    env, steps = top_transitions("spread_low_nearest", num_envs=16)
    buffer = ReplayBuffer(1000, env.num_robots, env.obs_dim(1))
    added = add_hindsight_goals(env, buffer, steps, np.random.default_rng(0))
    ends = steps[-1][3][..., :2]
    apart = np.linalg.norm(ends[:, :, None] - ends[:, None], axis=-1) + np.eye(3) * 1e9
    kept = int((apart.min(axis=(1, 2)) >= env.task.min_goal_separation).sum())
    assert kept > 0
    assert added == kept * len(steps) == len(buffer)
    # the goals are where the robots ended: at the last step every robot that the step's
    # start matching pairs with its own end point stands on its goal (distance 0 plus bonus 1)
    rows = buffer.next_obs[:added].reshape(kept, len(steps), 3, -1)[:, -1]  # (kept, N, D)
    nearest_goal_distance = rows[..., 4]  # goals nearest-first: the nearest goal's distance
    np.testing.assert_allclose(nearest_goal_distance, 0.0, atol=1e-5)
    last_rewards = buffer.reward[:added].reshape(kept, len(steps), 3)[:, -1]
    assert (last_rewards <= 1.0 + 1e-5).all() and (last_rewards == 1.0).mean() > 0.5


@pytest.mark.parametrize("flat", [False, True])
def test_future_goals_are_where_the_robots_were_at_that_step_or_later(flat, monkeypatch):
    """Each "future" row's goals are the robots' positions after one step t' >= t of the
    episode (all robots at the same t', as a set), spread out as the task's goals are; t' is
    drawn uniformly from t to the last step (not the last step alone, as "final" has it); the
    last step's rows are the "final" goals."""
    env, steps = top_transitions("spread_low_nearest", num_envs=32, flat=flat)
    buffer = ReplayBuffer(10_000, env.num_robots, env.obs_dim(env.num_levels - 1))
    seen = []

    def recording(env, obs, reward, next_obs, goals, new_goals):
        seen.append((next_obs.copy(), new_goals.copy()))
        return relabel_goals(env, obs, reward, next_obs, goals, new_goals)

    monkeypatch.setattr(hindsight, "relabel_goals", recording)
    added = add_hindsight_goals(env, buffer, steps, np.random.default_rng(0), "future")
    (next_obs, new_goals), count = seen[0], len(steps)
    assert added == len(buffer) == len(new_goals) > 0
    reached = np.stack([step[3][..., :2] for step in steps], axis=1)  # (B, T, N, 2)
    # which (env, t) each row came from: rows are env-major, the kept steps in order
    where = []
    for b in range(env.num_envs):
        for t in range(count):
            if len(where) < len(next_obs) and np.allclose(next_obs[len(where)], steps[t][3][b]):
                where.append((b, t))
    assert len(where) == added
    offsets, shares = [], []  # t' - t; and (t' - t) / (T - 1 - t) where t < T - 1
    for (b, t), goals in zip(where, new_goals, strict=True):
        matches = [
            later
            for later in range(t, count)
            if np.allclose(np.sort(goals, axis=0), np.sort(reached[b, later], axis=0), atol=1e-6)
        ]
        assert matches, (b, t)
        offsets.append(matches[0] - t)
        apart = np.linalg.norm(goals[:, None] - goals[None], axis=-1) + np.eye(3) * 1e9
        assert apart.min() >= env.task.min_goal_separation
        if t == count - 1:
            assert matches[0] == count - 1
        else:
            shares.append((matches[0] - t) / (count - 1 - t))
    assert 0 in offsets and max(offsets) > 0
    # uniform draws: the last step is drawn at rate 1 / (T - t) (about 0.3 here), the share of
    # the way to the last step averages 1/2
    last, mean = np.mean(np.equal(shares, 1.0)), np.mean(shares)
    assert len(shares) > 50
    assert last < 0.6, f"{last:.0%} of the rows before the last step drew the last step"
    assert 0.3 < mean < 0.7, f"the draws went {mean:.0%} of the way to the last step"


def order_free(points: np.ndarray) -> np.ndarray:
    """(..., P) keys of points (..., P, 2) sorted by x, then y: equal for the same set."""
    return np.sort(points[..., 0] * 1e3 + points[..., 1], axis=-1)


def goals_seen(obs: np.ndarray) -> np.ndarray:
    """(rows, M, 2) the goals that top-level rows (rows, N, D) of a straight goal view show
    robot 0: its position plus each goal's (distance, angle) pair."""
    pairs = obs[:, 0, 4 : 4 + 2 * 3].reshape(-1, 3, 2)
    bearing = np.stack((np.cos(pairs[..., 1]), np.sin(pairs[..., 1])), axis=-1)
    return obs[:, 0, None, :2] + pairs[..., :1] * bearing


@pytest.mark.parametrize("mode", ["final", "future"])
def test_a_training_episode_relabels_with_the_modes_goals(mode):
    """The profile's option, through the learner's own episode (`run_episode`): after the
    episode's B x T top-level rows, each relabelled row shows goals where the robots were
    after one step t' of its env, t' >= the row's step t: the last step ("final"), or one
    drawn uniformly from t on ("future", so mostly not the last)."""
    b = 16
    env, learning = one_training_episode(
        "spread_low_nearest", "mhddpg", hindsight_profile(mode), num_envs=b
    )
    buffer, count = learning.buffers[env.num_levels - 1], env.task.levels[-1].horizon
    rows = len(buffer)
    obs, next_obs = buffer.obs[:rows], buffer.next_obs[:rows]
    played = obs[: b * count].reshape(count, b, 3, -1)  # step-major: B rows per step
    reached = next_obs[: b * count, :, :2].reshape(count, b, 3, 2)  # (T, B, N, 2)
    np.testing.assert_array_equal(reached[:-1], played[1:, ..., :2])  # one row per env and step
    assert rows - b * count > b * count / 2  # most rows are relabelled (goals spread out)
    shares = []
    for state, goals in zip(
        obs[b * count :, :, :4], goals_seen(next_obs[b * count :]), strict=True
    ):
        same = np.abs(played[..., :4] - state).max(axis=(2, 3)) < 1e-6  # (T, B)
        assert same.sum() == 1  # the played row it relabels
        t, env_index = (int(i[0]) for i in np.nonzero(same))
        drawn = [
            later
            for later in range(count)
            if np.allclose(order_free(reached[later, env_index]), order_free(goals), atol=1e-3)
        ]
        assert drawn and drawn[0] >= t, (t, drawn)
        if t < count - 1:
            shares.append((drawn[0] - t) / (count - 1 - t))
    if mode == "final":
        assert shares and np.all(np.equal(shares, 1.0))
    else:  # the last step at rate 1 / (T - t), about 0.3; half the way there on average
        last, mean = np.mean(np.equal(shares, 1.0)), np.mean(shares)
        assert len(shares) > 30
        assert last < 0.6, f"{last:.0%} of the rows before the last step drew the last step"
        assert 0.3 < mean < 0.7, f"the draws went {mean:.0%} of the way to the last step"


def test_no_goal_order_is_leaked_by_the_relabelling():
    """The new goals come in random order (the env's goals are not ordered by robot)."""
    env, steps = top_transitions("spread_low", num_envs=64)
    buffer = ReplayBuffer(10_000, env.num_robots, env.obs_dim(1))
    added = add_hindsight_goals(env, buffer, steps, np.random.default_rng(0))
    last = buffer.next_obs[:added].reshape(-1, len(steps), 3, buffer.obs_dim)[:, -1]
    # robot 0's first goal (fixed order) is its own end point in about 1/3 of the episodes
    own_first = np.mean(last[:, 0, 4] < 1e-5)
    assert 0.15 < own_first < 0.55


def hindsight_profile(mode):
    return small_profile(hindsight_goals=mode)


@pytest.mark.parametrize("algo", ["mhddpg", "maddpg"])
def test_only_the_level_that_sees_the_task_goals_gets_the_relabelled_rows(algo):
    counts = {}
    for mode in ("off", "final"):
        _, learning = one_training_episode("spread_low_nearest", algo, hindsight_profile(mode))
        counts[mode] = ([len(b) for b in learning.buffers], list(learning.pending))
    (off_sizes, off_pending), (on_sizes, on_pending) = counts["off"], counts["final"]
    top = len(off_sizes) - 1
    assert on_sizes[:top] == off_sizes[:top]
    assert off_sizes[top] < on_sizes[top] <= 2 * off_sizes[top]
    assert on_pending == off_pending  # relabelled rows do not count toward update rounds


def train(*args):
    return subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", "train", "spread_low_nearest", "--algo", "mhddpg",
         "--profile", "strong", "--no-progress", "--episodes", "64", *args],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        (
            ["hindsight_goals=later"],
            "hindsight_goals must be one of off, final, future, got 'later'",
        ),
        (
            ["hindsight_goals=final", "reward.goal_term=coverage", "task.num_goals=2"],
            "needs as many goals as robots",
        ),
    ],
)
def test_bad_hindsight_settings_are_refused_in_one_line(tmp_path, changes, fragment):
    args = [part for change in changes for part in ("--set", change)]
    result = train("--out", str(tmp_path / "run"), *args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], lines
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("mode", ["final", "future"])
def test_a_hindsight_run_trains_and_records_the_option(tmp_path, mode):
    result = train("--out", str(tmp_path / "run"), "--set", f"hindsight_goals={mode}")
    assert result.returncode == 0, result.stderr
    config = (tmp_path / "run" / "config.json").read_text()
    assert f'"hindsight_goals": "{mode}"' in config
    # the learner relabelled (not only the config): beyond the 64 episodes' 64 x 5 top-level
    # rows, its checkpoint's top buffer holds relabelled ones
    state = load_checkpoint(latest_checkpoint(tmp_path / "run" / "checkpoints"))
    played = 64 * 5
    assert played + played / 2 < int(state["buffers"][1]["size"]) <= 2 * played
