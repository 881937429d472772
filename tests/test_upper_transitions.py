"""What MH-DDPG's abstract levels learn from (`Profile.upper_transitions`): in anchor mode a
top-level step can be stored with where the real robots got ("achieved") and with the
hindsight command that would have taken the abstract robots there ("hindsight", HAC).
`HierarchyEnv.achieved_transition` and `hindsight.hindsight_action` must give what the env itself
would have observed and paid."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from training_episode import one_training_episode

import mh_mujoco
from mh_mujoco.learn.hindsight import hindsight_action
from mh_mujoco.learn.profiles import PROFILES
from mh_mujoco.sim.robots import action_from_command, planar_command
from mh_mujoco.task import load_task


def anchored(name, **reward):
    spec = load_task(name)
    if reward:
        spec = dataclasses.replace(spec, reward=dataclasses.replace(spec.reward, **reward))
    return dataclasses.replace(spec, anchor=True)


def test_action_from_command_is_read_back_as_the_command():
    u = np.random.default_rng(0).uniform(-1.5, 1.5, (64, 3, 2))
    actions = action_from_command(u)
    assert actions.shape == (64, 3, 5) and actions.min() >= 0 and actions.max() <= 1
    np.testing.assert_allclose(planar_command(actions), np.clip(u, -1, 1))


@pytest.mark.parametrize(
    ("name", "reward"),
    [("spread_low_nearest", {}), ("spread_mid_nearest_rays", {"goal_distance": "geodesic"}),
     ("spread_low", {})],
)  # fmt: skip
def test_the_achieved_step_is_the_step_the_hindsight_command_makes(name, reward):
    """Env A: a top step, then level 0's segment with random actions. Env B (the same state
    at the top step's start): a top step with A's hindsight command. B's own reward and next
    observation are A's achieved ones (velocities aside: a re-synced robot is at rest)."""
    task = anchored(name, **reward)
    rng = np.random.default_rng(3)
    env_a, env_b = (mh_mujoco.make_env(task, num_envs=6, seed=0) for _ in range(2))
    env_a.reset(seed=11)
    env_b.reset(seed=11)
    start = env_a.level_state(1)[0].copy()
    env_a.step(rng.uniform(0, 1, (6, 3, 5)))
    while env_a.acting_level == 0:
        env_a.step(rng.uniform(0, 1, (6, 3, 5)))
    seen_next = env_a.observe(1).copy()  # what the top level sees as it acts again
    next_obs, reward_a, end = env_a.achieved_transition(1, start)
    np.testing.assert_array_equal(next_obs, seen_next)
    np.testing.assert_allclose(end, env_a.real.positions(), atol=1e-9)  # inside the bounds
    step_b = env_b.step(hindsight_action(env_a, 1, start, end))
    moved = np.abs(end - start) / env_a.abstract[0].step_size
    assert moved.max() <= 1.0  # every robot reachable in one free step, so B lands on `end`
    np.testing.assert_allclose(env_b.level_state(1)[0], end, atol=1e-9)
    np.testing.assert_allclose(step_b.reward, reward_a, atol=1e-5)
    positions, rest = np.r_[0:2], np.r_[4 : next_obs.shape[-1]]
    np.testing.assert_allclose(step_b.next_obs[..., positions], next_obs[..., positions], atol=1e-5)
    np.testing.assert_allclose(step_b.next_obs[..., rest], next_obs[..., rest], atol=1e-4)
    assert np.all(next_obs[..., 2:4] == 0)
    assert np.abs(reward_a).max() > 0.05


def strong(kind):
    return dataclasses.replace(PROFILES["strong"], upper_transitions=kind)


def one_episode(kind, *, num_envs=4):
    return one_training_episode(
        anchored("spread_low_nearest"), "mhddpg", strong(kind), num_envs=num_envs
    )


def top_rows(buffer, num_envs):
    """The top buffer's rows as (T, B, ...) arrays, in the order they were stored."""
    n = len(buffer)
    return {
        name: getattr(buffer, name)[:n].reshape((n // num_envs, num_envs) + getattr(buffer, name).shape[1:])
        for name in ("obs", "action", "reward", "next_obs")
    }  # fmt: skip


def test_achieved_rows_chain_through_where_the_real_robots_got():
    num_envs = 4
    env_plan, plan = one_episode("plan", num_envs=num_envs)
    env, achieved = one_episode("achieved", num_envs=num_envs)
    top = top_rows(achieved.buffers[1], num_envs)
    steps = env.task.levels[1].horizon
    assert top["obs"].shape[0] == steps  # one row per top step and env, as "plan" stores
    assert [len(b) for b in achieved.buffers] == [len(b) for b in plan.buffers]
    assert achieved.pending == plan.pending
    # each row's next state is the next row's state: the top level's real trajectory
    np.testing.assert_array_equal(top["next_obs"][:-1], top["obs"][1:])
    abstract = env.abstract[0]  # a real robot may stand beyond the abstract robots' bounds
    real_end = np.clip(env.real.positions(), abstract.low, abstract.high)
    np.testing.assert_allclose(top["next_obs"][-1][..., :2], real_end, atol=1e-5)
    # the plan rows' next states are the abstract robots' own moves, which the real ones miss
    plan_top = top_rows(plan.buffers[1], num_envs)
    assert np.abs(plan_top["next_obs"][:-1, ..., :2] - plan_top["obs"][1:, ..., :2]).max() > 0.05


def test_hindsight_rows_carry_the_command_that_reaches_the_achieved_state():
    num_envs = 4
    env, learning = one_episode("hindsight", num_envs=num_envs)
    top = top_rows(learning.buffers[1], num_envs)
    move = top["next_obs"][..., :2] - top["obs"][..., :2]
    u = np.clip(move / env.abstract[0].step_size, -1, 1)
    np.testing.assert_allclose(planar_command(top["action"]), u, atol=1e-5)
    _, achieved = one_episode("achieved", num_envs=num_envs)
    _, both = one_episode("both", num_envs=num_envs)
    assert len(both.buffers[1]) == 2 * len(achieved.buffers[1])
    assert len(both.buffers[0]) == len(achieved.buffers[0])
    assert both.pending == achieved.pending  # the extra hindsight rows count toward no round
    rows = top_rows(both.buffers[1], num_envs)  # per top step: the achieved row, then hindsight
    np.testing.assert_array_equal(rows["obs"][0::2], rows["obs"][1::2])
    np.testing.assert_array_equal(rows["reward"][0::2], rows["reward"][1::2])
    move = rows["next_obs"][1::2, ..., :2] - rows["obs"][1::2, ..., :2]
    u_both = np.clip(move / env.abstract[0].step_size, -1, 1)
    np.testing.assert_allclose(planar_command(rows["action"][1::2]), u_both, atol=1e-5)


def train(*args, task="spread_low_nearest"):
    return subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", "train", task, "--no-progress",
         "--episodes", "64", *args],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--algo", "mhddpg", "--profile", "strong", "--set", "upper_transitions=achieved"],
         "add --set task.anchor=True"),
        (["--algo", "maddpg", "--profile", "strong", "--set", "upper_transitions=achieved",
          "--set", "task.anchor=True"], "it needs --algo mhddpg"),
        (["--algo", "mhddpg", "--profile", "paper", "--set", "upper_transitions=hindsight",
          "--set", "task.anchor=True"], "needs action_head 'tanh'"),
        (["--algo", "mhddpg", "--profile", "strong", "--set", "upper_transitions=real"],
         "upper_transitions must be one of plan, achieved, hindsight, both"),
    ],
)  # fmt: skip
def test_bad_upper_transition_settings_are_refused_in_one_line(tmp_path, args, fragment):
    result = train("--out", str(tmp_path / "run"), *args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], lines
    assert not (tmp_path / "run").exists()


def test_a_hindsight_action_run_trains_and_records_the_option(tmp_path):
    result = train(
        "--out", str(tmp_path / "run"), "--algo", "mhddpg", "--profile", "strong",
        "--set", "upper_transitions=both", "--set", "task.anchor=True",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    config = (tmp_path / "run" / "config.json").read_text()
    assert '"upper_transitions": "both"' in config and '"anchor": true' in config
