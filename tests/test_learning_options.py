"""The reward and observation options beyond the paper (docs/MODEL.md, "Options"): matched goal
term, per-robot credit, target bonus, matched goal order. Each is checked against a hand-computed
case, and the paper's defaults are checked to give the paper's reward."""

import dataclasses
import itertools

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco import rewards
from mh_mujoco.task import RewardSpec, TaskError, load_task

# robot 0 at the origin, robot 1 at (3, 0); goal 0 at (3, 1), goal 1 at (0, 2)
ROBOTS = np.array([[[0.0, 0.0], [3.0, 0.0]]])
GOALS = np.array([[[3.0, 1.0], [0.0, 2.0]]])


def test_matching_is_the_least_total_distance_assignment():
    np.testing.assert_array_equal(rewards.matching(ROBOTS, GOALS), [[1, 0]])
    rng = np.random.default_rng(0)
    robots, goals = rng.uniform(-2, 2, (50, 3, 2)), rng.uniform(-2, 2, (50, 3, 2))
    match = rewards.matching(robots, goals)
    distances = rewards.goal_distances(robots, goals)
    costs = np.stack(
        [distances[:, np.arange(3), list(p)].sum(axis=1) for p in itertools.permutations(range(3))]
    )
    best = costs.min(axis=0)
    np.testing.assert_allclose(np.take_along_axis(distances, match[..., None], 2).sum((1, 2)), best)
    assert (np.sort(match, axis=1) == np.arange(3)).all()  # a permutation in every env


def test_matched_term_and_per_robot_credit_at_the_top():
    shared = RewardSpec(goal_term="matched")
    per_robot = RewardSpec(goal_term="matched", credit="per_robot")
    # robot 0 -> goal 1 at 2, robot 1 -> goal 0 at 1
    np.testing.assert_allclose(rewards.top_goal_reward(ROBOTS, GOALS, shared), [[-3.0, -3.0]])
    np.testing.assert_allclose(rewards.top_goal_reward(ROBOTS, GOALS, per_robot), [[-2.0, -1.0]])
    # the return is scored as the paper's coverage task: goal 0 by robot 1 (1), goal 1 by robot 0 (2)
    np.testing.assert_allclose(rewards.task_goal_term(ROBOTS, GOALS, shared), [-3.0])
    # coverage has no owner per goal: per-robot credit leaves the top term shared
    coverage = rewards.top_goal_reward(ROBOTS, GOALS, RewardSpec(credit="per_robot"))
    np.testing.assert_allclose(coverage, rewards.top_goal_reward(ROBOTS, GOALS, RewardSpec()))


def test_lower_level_credit():
    subgoals = np.array([[[0.0, 1.0], [3.0, 4.0]]])
    np.testing.assert_allclose(
        rewards.lower_goal_reward(ROBOTS, subgoals, RewardSpec()), [[-5.0, -5.0]]
    )
    np.testing.assert_allclose(
        rewards.lower_goal_reward(ROBOTS, subgoals, RewardSpec(credit="per_robot")), [[-1.0, -4.0]]
    )


def _env(task, **changes):
    spec = load_task(task)
    reward = dataclasses.replace(spec.reward, **changes.pop("reward", {}))
    return mh_mujoco.make_env(
        dataclasses.replace(spec, reward=reward, **changes), num_envs=4, seed=2
    )


def test_per_robot_credit_and_bonus_at_level_0():
    env = _env("spread_low", reward={"credit": "per_robot", "target_bonus": 2.0})
    env.reset(seed=1)
    env.step(np.full((4, 3, 5), 0.2))  # the top level: no move, subgoals = spawns
    step = env.step(np.full((4, 3, 5), 0.2))  # level 0, no command: robots stay on their subgoals
    assert step.level == 0
    own = np.linalg.norm(env.real.positions() - env.subgoals[0], axis=-1)
    assert (own < 0.1).all()
    penalty = step.reward - (-own + 2.0)
    np.testing.assert_allclose(penalty, 0.0, atol=1e-5)  # no contacts at rest on the spawns


def test_target_bonus_counts_only_robots_on_their_own_goal():
    env = _env(
        "spread_low", reward={"goal_term": "matched", "credit": "per_robot", "target_bonus": 5.0}
    )
    env.reset(seed=1)
    # put abstract robot 0 of every env on a goal: the top step with a no-op command keeps it there
    env.abstract[0].positions[:, 0] = env.goals[:, 0]
    step = env.step(np.full((4, 3, 5), 0.2))
    own = rewards.own_goal_distances(env.abstract[0].positions, env.goals, env.task.reward)
    np.testing.assert_allclose(step.reward, -own + 5.0 * (own <= 0.1), rtol=1e-5)
    assert (step.reward[:, 0] == 5.0).all()


def test_subgoal_bonus_replaces_the_target_bonus_below_the_top_only():
    """reward.subgoal_bonus: level 0 pays it, the top level keeps target_bonus; None: the
    target bonus at every level."""
    for subgoal_bonus, paid in ((None, 2.0), (7.0, 7.0), (0.0, 0.0)):
        env = _env(
            "spread_low",
            reward={
                "goal_term": "matched", "credit": "per_robot", "target_bonus": 2.0,
                "subgoal_bonus": subgoal_bonus,
            },
        )  # fmt: skip
        env.reset(seed=1)
        env.abstract[0].positions[:, 0] = env.goals[:, 0]  # abstract robot 0 on its goal
        top = env.step(np.full((4, 3, 5), 0.2))  # no move: subgoals where the abstract robots are
        own = rewards.own_goal_distances(env.abstract[0].positions, env.goals, env.task.reward)
        np.testing.assert_allclose(top.reward, -own + 2.0 * (own <= 0.1), rtol=1e-5)
        step = env.step(np.full((4, 3, 5), 0.2))  # level 0 at rest: robots 1, 2 on their subgoals
        own = np.linalg.norm(env.real.positions() - env.subgoals[0], axis=-1)
        assert step.level == 0 and (own[:, 1:] < 0.1).all() and (own[:, 0] > 0.1).all()
        np.testing.assert_allclose(step.reward, -own + paid * (own <= 0.1), atol=1e-5)


def test_a_subgoal_bonus_that_is_not_finite_is_refused():
    with pytest.raises(TaskError, match="subgoal_bonus must be a finite number"):
        dataclasses.replace(load_task("spread_low"), reward=RewardSpec(subgoal_bonus=float("nan")))


def test_team_share_mixes_level_0s_goal_rewards_and_leaves_the_top_and_contacts_alone():
    """reward.subgoal_team_share s: robot i's level-0 goal reward (term and bonus) becomes
    (1 - s) r_i + s mean_j r_j; the top level's reward is unchanged."""
    base = {"goal_term": "matched", "credit": "per_robot", "target_bonus": 2.0}
    for share in (0.0, 0.5, 1.0):
        env = _env("spread_low", reward={**base, "subgoal_team_share": share})
        env.reset(seed=1)
        env.abstract[0].positions[:, 0] = env.goals[:, 0]  # robot 0's subgoal far from its spawn
        top = env.step(np.full((4, 3, 5), 0.2))
        own_goal = rewards.own_goal_distances(env.abstract[0].positions, env.goals, env.task.reward)
        np.testing.assert_allclose(top.reward, -own_goal + 2.0 * (own_goal <= 0.1), rtol=1e-5)
        step = env.step(np.full((4, 3, 5), 0.2))  # level 0 at rest, no contacts
        own = np.linalg.norm(env.real.positions() - env.subgoals[0], axis=-1)
        alone = -own + 2.0 * (own <= 0.1)
        expected = (1 - share) * alone + share * alone.mean(axis=1, keepdims=True)
        np.testing.assert_allclose(step.reward, expected, atol=1e-5)
        # the robots on their subgoals share in robot 0's distance exactly when share > 0
        assert (step.reward[:, 1] < 2.0 - 1e-3).all() == (share > 0)


def test_a_team_share_out_of_range_or_without_per_robot_credit_is_refused():
    spec = load_task("spread_low")
    for share in (-0.1, 1.5, float("nan")):
        with pytest.raises(TaskError, match="subgoal_team_share must be (in|a finite number)"):
            dataclasses.replace(
                spec, reward=RewardSpec(credit="per_robot", subgoal_team_share=share)
            )
    with pytest.raises(TaskError, match="subgoal_team_share needs credit 'per_robot'"):
        dataclasses.replace(spec, reward=RewardSpec(subgoal_team_share=0.5))


def test_matched_goal_order_puts_each_robots_matched_goal_first():
    env = _env("spread_low", goal_order="matched")
    obs = env.reset(seed=4)
    positions = env.abstract[0].positions
    match = rewards.matching(positions, env.goals)
    for i in range(3):
        for slot in range(3):
            owner = (i + slot) % 3  # slot r holds the matched goal of robot i + r
            goal = env.goals[np.arange(4), match[:, owner]]
            delta = goal - positions[:, i]
            d = obs[:, i, 4 + 2 * slot]
            a = obs[:, i, 5 + 2 * slot]
            np.testing.assert_allclose(d, np.linalg.norm(delta, axis=-1), rtol=1e-5)
            np.testing.assert_allclose(a, np.arctan2(delta[:, 1], delta[:, 0]), atol=1e-5)


def test_nearest_goal_order_sorts_each_robots_goals_by_its_own_distance():
    env = _env("spread_low", goal_order="nearest")
    obs = env.reset(seed=4)
    positions = env.abstract[0].positions
    distances = rewards.goal_distances(positions, env.goals)  # (B, N, M)
    for i in range(3):
        order = np.argsort(distances[:, i], axis=1)  # robot i's own order, nearest first
        for slot in range(3):
            goal = env.goals[np.arange(4), order[:, slot]]
            delta = goal - positions[:, i]
            np.testing.assert_allclose(
                obs[:, i, 4 + 2 * slot], np.linalg.norm(delta, axis=-1), rtol=1e-5
            )
            np.testing.assert_allclose(
                obs[:, i, 5 + 2 * slot], np.arctan2(delta[:, 1], delta[:, 0]), atol=1e-5
            )
    # the robots' orders differ (it is no shared assignment)
    assert (np.argsort(distances[:, 0], 1) != np.argsort(distances[:, 1], 1)).any()


def test_defaults_keep_the_papers_reward():
    env = _env("spread_low")
    env.reset(seed=1)
    step = env.step(np.random.default_rng(0).uniform(size=(4, 3, 5)))
    expected = rewards.coverage_term(env.abstract[0].positions, env.goals)
    np.testing.assert_allclose(step.reward, np.repeat(expected[:, None], 3, 1), rtol=1e-5)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"reward": RewardSpec(credit="mine")}, "unknown reward credit"),
        ({"goal_order": "sorted"}, "unknown goal_order"),
        ({"reward": RewardSpec(goal_term="matched"), "num_goals": 2}, "num_robots == num_goals"),
        ({"goal_order": "matched", "num_goals": 4}, "num_robots == num_goals"),
        ({"reward": RewardSpec(target_bonus=float("nan"))}, "target_bonus"),
    ],
)
def test_bad_options_are_refused_with_what_is_valid(changes, message):
    with pytest.raises(TaskError, match=message):
        dataclasses.replace(load_task("spread_low"), **changes)


def test_matched_term_rewards_the_step_by_the_matching_at_its_start():
    env = _env("spread_low", reward={"goal_term": "matched", "credit": "per_robot"})
    env.reset(seed=1)
    start = env.abstract[0].positions.copy()
    match = rewards.matching(start, env.goals)
    # robot 0 jumps onto the goal robot 1 is matched with: the end positions match otherwise
    target = np.take_along_axis(env.goals, match[:, 1:2, None], axis=1)[:, 0]
    command = np.clip((target - start[:, 0]) / env.abstract[0].step_size, -1, 1)
    actions = np.full((4, 3, 5), 0.2)
    actions[:, 0] = 0.0
    actions[:, 0, 1], actions[:, 0, 2] = np.maximum(-command[:, 0], 0), np.maximum(command[:, 0], 0)
    actions[:, 0, 3], actions[:, 0, 4] = np.maximum(-command[:, 1], 0), np.maximum(command[:, 1], 0)
    step = env.step(actions)
    assert (rewards.matching(env.abstract[0].positions, env.goals) != match).any()
    own = np.take_along_axis(env.goals, match[..., None], axis=1)
    expected = -np.linalg.norm(env.abstract[0].positions - own, axis=-1)
    np.testing.assert_allclose(step.reward, expected, rtol=1e-5)
