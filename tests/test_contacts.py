"""Contacts count in any physics substep of a real step, not only in the last one.

A point mass at its top speed (2 m/s) moves 0.04 m per substep (0.02 s), 0.2 m per real step
of 5 substeps. In a hand-built arena with one thin post, a robot grazes the post (or another
robot) with a few millimetres of overlap: MuJoCo detects the contact in the middle substeps of
a step, the contact pushes the robot off, and at the step's last substep it is clear again.
The step's penalty must still count it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.task import TaskSpec

POST_ARENA = """<mujoco model="post">
  <worldbody>
    <geom name="floor" type="plane" size="2.5 2.5 0.1"/>
    <site name="bounds" type="box" size="2 2 0.001"/>
    <site name="spawn_region" type="box" pos="0 -1.5 0.002" size="1.9 0.4 0.001"/>
    <site name="goal_region" type="box" pos="0 1.5 0.002" size="1.9 0.4 0.001"/>
    <body name="obstacles">
      <geom name="post" type="cylinder" pos="0 0 0.15" size="0.02 0.15"/>
    </body>
  </worldbody>
</mujoco>
"""
SPEED = 2.0  # m/s, the point mass's top speed at mu_0 = 5
SUBSTEP_TRAVEL = 0.04  # m per 0.02 s substep at SPEED


def _post_env(tmp_path: Path, num_robots: int):
    path = tmp_path / "post.xml"
    path.write_text(POST_ARENA)
    task = TaskSpec(name="post", arena=str(path), num_robots=num_robots, num_goals=num_robots)
    env = mh_mujoco.make_env(task, num_envs=1, seed=0, flat=True)
    env.reset()
    assert env.scene.model.opt.timestep == pytest.approx(SUBSTEP_TRAVEL / SPEED)
    assert env.task.physics_substeps == 5
    return env


def _launch(env, start: np.ndarray, vx: np.ndarray) -> np.ndarray:
    """Put the robots at `start` (N, 2) moving at `vx` (N,) m/s along x; return the (1, N, 5)
    actions that keep them at that speed."""
    env.real.reset(np.arange(1), start[None], env.goals)
    env.real.qvel[0, env.scene.qvel_xy[:, 0]] = vx
    actions = np.zeros((1, len(vx), 5))
    actions[0, vx > 0, 2] = 1.0  # right
    actions[0, vx < 0, 1] = 1.0  # left
    return actions


def _pass(env, actions: np.ndarray, steps: int = 4):
    """Step the env; per step: the contact-penalty mean, the contacts the env reported, and
    the contact sensors as of the last substep (what sampling only that substep would see)."""
    penalties, reported, last_substep = [], [], []
    for _ in range(steps):
        step = env.step(actions)
        penalties.append(step.info["reward/contact"])
        reported.append(env.real.contacts())
        last_substep.append(env.real.sensordata[0].copy())
    return np.array(penalties), reported, np.array(last_substep)


def test_obstacle_grazed_mid_step_is_penalised(tmp_path: Path) -> None:
    env = _post_env(tmp_path, num_robots=1)
    # The disc (radius 0.1) passes 0.11 m from the post's axis (radius 0.02): 1 cm overlap
    # while |x| < 0.048 m. From x = -0.31 at 2 m/s the substep states are at -0.31 + 0.04 j:
    # j = 6 (-0.07) is clear and j = 7 (-0.03) touches, the third substep of the second real
    # step (substeps j = 5..9); the contact pushes the disc off before that step's last one.
    actions = _launch(env, np.array([[-0.31, 0.11]]), np.array([SPEED]))
    penalties, reported, last_substep = _pass(env, actions)
    assert (last_substep == 0).all(), "the disc is clear at the last substep of every step"
    hits = np.array([obstacle[0, 0] for _, obstacle in reported])
    np.testing.assert_array_equal(hits, [False, True, False, False])
    np.testing.assert_allclose(penalties, [0.0, -10.0, 0.0, 0.0])  # obstacle_hit = -10
    assert env.real.positions()[0, 0, 0] > 0.1  # it went on past the post


def test_robots_grazing_mid_step_are_penalised(tmp_path: Path) -> None:
    env = _post_env(tmp_path, num_robots=2)
    # Two discs on lines 0.18 m apart (2 cm overlap), driving at each other, far from the post:
    # they touch while |dx| < 0.087 m. dx = -0.61 + 0.08 j: first touch at j = 7 (-0.05).
    start = np.array([[-0.305, -0.71], [0.305, -0.89]])
    actions = _launch(env, start, np.array([SPEED, -SPEED]))
    penalties, reported, last_substep = _pass(env, actions)
    assert (last_substep == 0).all(), "the discs are clear at the last substep of every step"
    pairs = np.array([robot[0] for robot, _ in reported])  # (steps, 2)
    np.testing.assert_array_equal(pairs, [[0, 0], [1, 1], [0, 0], [0, 0]])
    assert not any(obstacle.any() for _, obstacle in reported)
    np.testing.assert_allclose(penalties, [0.0, -1.0, 0.0, 0.0])  # robot_collision = -1 each
