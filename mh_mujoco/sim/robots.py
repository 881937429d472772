"""The two robot kinds and how the 5-output action becomes their MuJoCo controls.

Action (paper IV.C): 5 values in [0, 1] for (no-op, left, right, down, up); the planar command
is u = (right - left, up - down) in [-1, 1]^2, world frame.

* point mass: ctrl = mu_0 * u, a force in N on each slide joint (MPE semantics). With the
  joints' damping of 2.5 N s/m the top speed is v0 = mu_0 / 2.5 m/s (2 m/s at mu_0 = 5, as in MPE).
* differential drive: u is the desired world-frame velocity direction, scaled to v0. A unicycle
  law turns it into forward speed v = v0 * <u, heading> and turn rate w = k * (heading x u),
  then into wheel speeds (v -+ w * track / 2) / wheel_radius for the velocity actuators.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mh_mujoco.task import ASSETS_DIR, ROBOT_KINDS

ROBOTS_DIR = ASSETS_DIR / "robots"
ACTION_DIM = 5
DAMPING = 2.5  # N s/m per kg (MPE: 0.25 per 0.1 s step); the diff-drive's speed matches it
ROBOT_RADIUS = 0.1  # m, both kinds


@dataclass(frozen=True, kw_only=True)
class RobotModel:
    """Static facts about one robot kind."""

    kind: str
    """One of ROBOT_KINDS."""
    xml: Path
    """The robot's MJCF file."""
    free_joint: bool
    """True when the scene attaches the robot with a free joint (diff-drive)."""
    radius: float = ROBOT_RADIUS
    """Footprint radius (m), for spawning and the contact reward."""
    wheel_radius: float = 0.035
    """Diff-drive wheel radius (m)."""
    track: float = 0.17
    """Diff-drive distance between the wheels (m)."""
    turn_gain: float = 10.0
    """Diff-drive turn rate (rad/s) per unit of heading error sine."""

    def top_speed(self, mu0: float) -> float:
        """v0 (m/s): the steady speed at full command with level-0 sensitivity mu0."""
        return mu0 / DAMPING


def robot_model(kind: str) -> RobotModel:
    """The RobotModel of a kind name."""
    if kind == "point_mass":
        return RobotModel(kind=kind, xml=ROBOTS_DIR / "point_mass.xml", free_joint=False)
    if kind == "diff_drive":
        return RobotModel(kind=kind, xml=ROBOTS_DIR / "diff_drive.xml", free_joint=True)
    raise ValueError(f"unknown robot kind {kind!r}; valid: {', '.join(ROBOT_KINDS)}")


def check_actions(actions: np.ndarray, num_envs: int, num_robots: int) -> np.ndarray:
    """Validate a batch of actions and return it as float64.

    Args:
        actions: (B, N, 5) values, nominally in [0, 1] (values outside are clipped).

    Raises:
        ValueError: wrong shape or non-finite values; the message names the expected shape.
    """
    actions = np.asarray(actions)
    expected = (num_envs, num_robots, ACTION_DIM)
    if actions.shape != expected:
        raise ValueError(f"actions must have shape (B, N, 5) = {expected}, got {actions.shape}")
    if not np.issubdtype(actions.dtype, np.number):
        raise ValueError(f"actions must be numbers, got dtype {actions.dtype}")
    actions = actions.astype(np.float64, copy=False)
    if not np.isfinite(actions).all():
        raise ValueError(f"actions of shape {expected} must be finite (no NaN or inf)")
    return np.clip(actions, 0.0, 1.0)


def planar_command(actions: np.ndarray) -> np.ndarray:
    """(B, N, 5) actions in [0, 1] -> (B, N, 2) command u = (right - left, up - down)."""
    return np.stack((actions[..., 2] - actions[..., 1], actions[..., 4] - actions[..., 3]), axis=-1)


def action_from_command(u: np.ndarray) -> np.ndarray:
    """Inverse of `planar_command`: a (..., 2) command u, clipped to [-1, 1]^2, as (..., 5)
    actions (0, max(-u_x, 0), max(u_x, 0), max(-u_y, 0), max(u_y, 0)): the tanh head's
    encoding, which `planar_command` reads back as exactly u."""
    u = np.clip(u, -1.0, 1.0)
    actions = np.zeros(u.shape[:-1] + (ACTION_DIM,))
    actions[..., 1] = np.maximum(-u[..., 0], 0.0)
    actions[..., 2] = np.maximum(u[..., 0], 0.0)
    actions[..., 3] = np.maximum(-u[..., 1], 0.0)
    actions[..., 4] = np.maximum(u[..., 1], 0.0)
    return actions


def command_from_velocity(velocity: np.ndarray, top_speed: float) -> np.ndarray:
    """Inverse of the command scale: a desired (..., 2) velocity -> (..., 5) action in [0, 1].

    Used by scripted policies. Each axis is split into its positive and negative parts.
    """
    return action_from_command(velocity / top_speed)


def point_mass_controls(u: np.ndarray, mu0: float) -> np.ndarray:
    """(B, N, 2) command -> (B, N, 2) slide forces (N)."""
    return mu0 * u


def diff_drive_controls(
    u: np.ndarray, heading: np.ndarray, robot: RobotModel, mu0: float
) -> np.ndarray:
    """(B, N, 2) world command and (B, N) yaw -> (B, N, 2) wheel speeds (left, right), rad/s."""
    cos, sin = np.cos(heading), np.sin(heading)
    v0 = robot.top_speed(mu0)
    forward = v0 * np.clip(u[..., 0] * cos + u[..., 1] * sin, -1.0, 1.0)
    turn = robot.turn_gain * np.clip(cos * u[..., 1] - sin * u[..., 0], -1.0, 1.0)
    half = turn * robot.track / 2
    wheels = np.stack((forward - half, forward + half), axis=-1) / robot.wheel_radius
    # keep the turn: scale both wheels down together when one would exceed the top speed
    limit = v0 / robot.wheel_radius
    peak = np.abs(wheels).max(axis=-1, keepdims=True)
    return wheels * np.minimum(1.0, limit / np.maximum(peak, 1e-9))
