"""Bad input never breaks the env: a ValueError that names the valid range, never a crash."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import mh_mujoco
from mh_mujoco.task import LevelSpec, RewardSpec, TaskError, TaskSpec, load_task

BASE = load_task("spread_low")


@pytest.fixture(scope="module")
def env():
    return mh_mujoco.make_env("spread_low", num_envs=2, seed=0, flat=True)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    arrays(
        np.float64,
        st.sampled_from([(2, 3, 5), (2, 3, 4), (1, 3, 5), (2, 2, 5), (6, 5), (2, 3, 5, 1)]),
        elements=st.floats(allow_nan=True, allow_infinity=True, width=64),
    )
)
def test_any_action_array_is_accepted_or_refused_with_the_expected_shape(env, actions):
    env.reset(seed=0)
    if actions.shape != (2, 3, 5) or not np.isfinite(actions).all():
        with pytest.raises(ValueError, match=r"\(2, 3, 5\)"):
            env.step(actions)
    else:  # out-of-range values are clipped to [0, 1]
        step = env.step(actions)
        np.testing.assert_array_equal(step.action, np.clip(actions, 0, 1))
        assert np.isfinite(step.next_obs).all()


def test_non_numeric_actions_are_refused(env):
    env.reset()
    with pytest.raises(ValueError, match="numbers"):
        env.step(np.full((2, 3, 5), "a"))


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"num_robots": 0}, "num_robots"),
        ({"num_robots": -2}, "num_robots"),
        ({"num_goals": 0}, "num_goals"),
        ({"levels": ()}, "at least one level"),
        ({"robot": "hovercraft"}, "point_mass"),
        ({"success_radius": 0.0}, "success_radius"),
        ({"control_dt": -0.1}, "control_dt"),
        ({"physics_substeps": 0}, "physics_substeps"),
        ({"reward": RewardSpec(goal_term="nearest")}, "valid: coverage, assigned"),
        (
            {"reward": RewardSpec(goal_term="assigned"), "num_robots": 2, "num_goals": 3},
            "needs num_robots == num_goals",
        ),
        (
            {
                "levels": (
                    LevelSpec(sensitivity=30.0, horizon=8),
                    LevelSpec(sensitivity=5.0, horizon=5),
                )
            },
            "must not decrease",
        ),
    ],
)
def test_task_spec_validation(changes, message):
    with pytest.raises(TaskError, match=message):
        dataclasses.replace(BASE, **changes)


@pytest.mark.parametrize("horizon", [0, -1, 2.5])
def test_level_horizon_must_be_a_positive_integer(horizon):
    with pytest.raises(TaskError, match="horizon"):
        LevelSpec(sensitivity=5.0, horizon=horizon)


@pytest.mark.parametrize("sensitivity", [0.0, -5.0, float("nan"), float("inf")])
def test_level_sensitivity_must_be_positive_and_finite(sensitivity):
    with pytest.raises(TaskError, match="sensitivity"):
        LevelSpec(sensitivity=sensitivity, horizon=8)


def test_unknown_task_and_broken_task_files(tmp_path):
    with pytest.raises(TaskError, match="known tasks: .*spread_mid"):
        load_task("no_such_task")
    with pytest.raises(TaskError, match="does not exist"):
        load_task(str(tmp_path / "missing.py"))
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(TaskError, match="failed to import"):
        load_task(str(broken))
    empty = tmp_path / "empty.py"
    empty.write_text("x = 1\n")
    with pytest.raises(TaskError, match="TASK = TaskSpec"):
        load_task(str(empty))


def test_task_round_trips_through_dict():
    assert TaskSpec.from_dict(BASE.to_dict()) == BASE


@pytest.mark.parametrize("num_envs", [0, -1])
def test_make_env_refuses_non_positive_env_counts(num_envs):
    with pytest.raises(ValueError, match="num_envs"):
        mh_mujoco.make_env("spread_low", num_envs=num_envs)


def test_observe_refuses_unknown_levels(env):
    env.reset()
    with pytest.raises(ValueError, match=r"level must be in \[0, 0\]"):
        env.observe(1)
