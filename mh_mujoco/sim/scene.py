"""Compose a scene: an arena + N robots + M goal markers, with dm_control.mjcf.

Robots are attached as `robot{i}/`; goals are visual-only mocap bodies `goal{j}` (green boxes)
that the real level moves at reset. Contact sensors report robot-robot and robot-obstacle
contacts, so contact events come out of `sensordata` in one batched read. Geom groups sort
what range sensors see (`sim/rays.py`): robot geoms are put in ROBOT_GROUP, goal markers and
the arena's visual-only geoms in MARKER_GROUP (both drawn by default, like group 0).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import mujoco
import numpy as np
from dm_control import mjcf

from mh_mujoco.sim.arena_types import Arena
from mh_mujoco.sim.rays import MARKER_GROUP, ROBOT_GROUP
from mh_mujoco.sim.robots import RobotModel, robot_model

GOAL_RGBA = (0.1, 0.75, 0.2, 0.9)
GOAL_HALF_SIZE = 0.06  # m, the green box's half side
HIDDEN_Z = -10.0  # goal markers of unused slots are parked below the floor


@dataclass(frozen=True, kw_only=True)
class Scene:
    """A compiled scene and the addresses the real level reads and writes.

    Attributes (N robots, M goals):
        model: the compiled MjModel.
        xml: the composed MJCF text (with `assets`, enough to recompile or render it).
        assets: mesh file name -> bytes, as referenced by `xml`.
        robot: the RobotModel of the robots.
        qpos_xy: (N, 2) qpos addresses of each robot's planar x, y.
        qvel_xy: (N, 2) qvel addresses of each robot's planar velocity.
        qpos_quat: (N,) address of each robot's free-joint quaternion (diff-drive), else -1.
        qpos_root: (N,) address of each robot's first qpos (its state block start).
        ctrl: (N, 2) actuator indices (force x/y, or wheel left/right).
        goal_mocap: (M,) mocap indices of the goal markers.
        contact_robot: (N, N) sensordata address of the robot i / robot j contact flag, -1 on
            the diagonal; symmetric.
        contact_obstacle: (N,) sensordata address of robot i's obstacle contact flag, or -1
            when the arena has no obstacles.
        robot_body: (N,) body id of each robot's base body (its rays' excluded body).
        spawn_height: z (m) of a robot's root body at rest.
    """

    model: mujoco.MjModel
    xml: str
    assets: dict[str, bytes]
    robot: RobotModel
    qpos_xy: np.ndarray
    qvel_xy: np.ndarray
    qpos_quat: np.ndarray
    qpos_root: np.ndarray
    ctrl: np.ndarray
    goal_mocap: np.ndarray
    contact_robot: np.ndarray
    contact_obstacle: np.ndarray
    robot_body: np.ndarray
    spawn_height: float


def _has_obstacles(root: mjcf.RootElement) -> bool:
    body = root.find("body", "obstacles")
    return body is not None and len(body.find_all("geom")) > 0


def compose_mjcf(
    arena: Arena, robot: RobotModel, num_robots: int, num_goals: int, timestep: float
) -> mjcf.RootElement:
    """Build the composed MJCF element tree (not compiled)."""
    root = mjcf.from_path(str(arena.path))
    root.option.timestep = timestep
    root.option.integrator = "implicitfast"  # stiff wheel velocity servos stay stable
    if not robot.free_joint:  # point masses float above the floor: skip its collision tests
        floor = root.find("geom", "floor")
        floor.contype, floor.conaffinity = 0, 0
    for geom in root.find_all("geom"):  # decoration: out of the rays' sight
        visual = geom.contype == 0 and geom.conaffinity == 0 and geom.name != "floor"
        if visual and (geom.group or 0) in (0, ROBOT_GROUP):
            geom.group = MARKER_GROUP
    for i in range(num_robots):
        part = mjcf.from_path(str(robot.xml))
        part.model = f"robot{i}"
        for geom in part.find_all("geom"):
            geom.group = ROBOT_GROUP
        frame = root.attach(part)
        if robot.free_joint:
            frame.add("freejoint")
    for j in range(num_goals):
        goal = root.worldbody.add("body", name=f"goal{j}", mocap=True, pos=[0, 0, HIDDEN_Z])
        goal.add(
            "geom",
            name=f"goal{j}",
            type="box",
            size=[GOAL_HALF_SIZE] * 3,
            rgba=GOAL_RGBA,
            contype=0,
            conaffinity=0,
            group=MARKER_GROUP,
        )
    obstacles = _has_obstacles(root)
    for i in range(num_robots):
        if obstacles:
            root.sensor.add(
                "contact",
                name=f"contact_obstacle_{i}",
                subtree1=f"robot{i}/",
                subtree2="obstacles",
                data="found",
                num=1,
            )
        for j in range(i + 1, num_robots):
            root.sensor.add(
                "contact",
                name=f"contact_robot_{i}_{j}",
                subtree1=f"robot{i}/",
                subtree2=f"robot{j}/",
                data="found",
                num=1,
            )
    return root


def _hide_decoration_from_rays(model: mujoco.MjModel) -> None:
    """Visual-only arena geoms whose contype/conaffinity came from a default class (which
    `compose_mjcf` cannot see) go to MARKER_GROUP too, in the compiled model."""
    top = model.body_rootid[model.geom_bodyid]  # each geom's child of worldbody (0: world)
    names = [model.body(b).name for b in top]
    in_robot = np.array([name.startswith("robot") for name in names], dtype=bool)
    visual = (model.geom_contype == 0) & (model.geom_conaffinity == 0) & ~in_robot
    visual &= np.isin(model.geom_group, (0, ROBOT_GROUP))
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if floor >= 0:
        visual[floor] = False
    model.geom_group[visual] = MARKER_GROUP


def compile_scene(root: mjcf.RootElement) -> tuple[mujoco.MjModel, str, dict[str, bytes]]:
    """Compile a composed MJCF tree through its XML text, so the text alone reproduces it."""
    xml = root.to_xml_string()
    assets = {name: data for name, data in root.get_assets().items()}
    return mujoco.MjModel.from_xml_string(xml, assets), xml, assets


def compose_scene(
    arena: Arena, robot_kind: str, num_robots: int, num_goals: int, timestep: float
) -> Scene:
    """Compose and compile a scene of `num_robots` robots of `robot_kind` in `arena`."""
    robot = robot_model(robot_kind)
    root = compose_mjcf(arena, robot, num_robots, num_goals, timestep)
    model, xml, assets = compile_scene(root)
    _hide_decoration_from_rays(model)

    qpos_xy = np.zeros((num_robots, 2), dtype=np.int64)
    qvel_xy = np.zeros((num_robots, 2), dtype=np.int64)
    qpos_quat = np.full(num_robots, -1, dtype=np.int64)
    qpos_root = np.zeros(num_robots, dtype=np.int64)
    ctrl = np.zeros((num_robots, 2), dtype=np.int64)
    for i in range(num_robots):
        if robot.free_joint:
            free = int(model.body(f"robot{i}/").jntadr[0])  # the attachment frame's free joint
            adr, vadr = int(model.jnt_qposadr[free]), int(model.jnt_dofadr[free])
            qpos_xy[i] = (adr, adr + 1)
            qvel_xy[i] = (vadr, vadr + 1)
            qpos_quat[i] = adr + 3
            qpos_root[i] = adr
            ctrl[i] = (
                model.actuator(f"robot{i}/wheel_left").id,
                model.actuator(f"robot{i}/wheel_right").id,
            )
        else:
            jx, jy = model.joint(f"robot{i}/slide_x"), model.joint(f"robot{i}/slide_y")
            qpos_xy[i] = (int(jx.qposadr[0]), int(jy.qposadr[0]))
            qvel_xy[i] = (int(jx.dofadr[0]), int(jy.dofadr[0]))
            qpos_root[i] = int(jx.qposadr[0])
            ctrl[i] = (
                model.actuator(f"robot{i}/force_x").id,
                model.actuator(f"robot{i}/force_y").id,
            )
    goal_mocap = np.array(
        [model.body_mocapid[model.body(f"goal{j}").id] for j in range(num_goals)], dtype=np.int64
    )
    contact_robot = np.full((num_robots, num_robots), -1, dtype=np.int64)
    contact_obstacle = np.full(num_robots, -1, dtype=np.int64)
    for s in range(model.nsensor):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, s) or ""
        adr = int(model.sensor_adr[s])
        if name.startswith("contact_robot_"):
            i, j = (int(x) for x in name.rsplit("_", 2)[1:])
            contact_robot[i, j] = contact_robot[j, i] = adr
        elif name.startswith("contact_obstacle_"):
            contact_obstacle[int(name.rsplit("_", 1)[1])] = adr
    robot_body = np.array([model.body(f"robot{i}/base").id for i in range(num_robots)])
    # a free-joint robot's root frame rests on the floor; slide-joint robots have no z in qpos
    spawn_height = float(model.qpos0[qpos_root[0] + 2]) if robot.free_joint else 0.0
    return Scene(
        model=model,
        xml=xml,
        assets=assets,
        robot=robot,
        qpos_xy=qpos_xy,
        qvel_xy=qvel_xy,
        qpos_quat=qpos_quat,
        qpos_root=qpos_root,
        ctrl=ctrl,
        goal_mocap=goal_mocap,
        contact_robot=contact_robot,
        contact_obstacle=contact_obstacle,
        robot_body=robot_body,
        spawn_height=spawn_height,
    )
