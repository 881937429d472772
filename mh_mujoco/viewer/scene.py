"""The 3D nodes of one rollout in a viser scene, posed frame by frame.

Layers (each a parent node that can be hidden): `arena` (static bodies: floor, walls,
obstacles), `robots` (every body of each robot's subtree), `goals` (the green mocap boxes),
`trails` (each robot's path so far), per abstract level k >= 1 `abstract_k` (red translucent
discs) and `subgoals_{k-1}` (red markers of level k-1's subgoals), and `rays` (amber range-sensor
rays of the current step, when the rollout has them). Node positions come from the
rollout's recorded body poses; the scene depends on a Rollout only, never on a live env.

Every change from one frame to the next is a pose: the trails too. A viser client applies pose
updates in the frame it receives them, but property updates (a line's points) only after a
React re-render, frames later on a slow client: trails made of changing points ran behind the
robots (and an exported page's clock). So an episode's trail is built once, one node per step
(that step's segment of every robot), stored TRAIL_HIDE away (out of any view), and a step's
node is drawn by moving it back by -TRAIL_HIDE. Rays the same way: one node per frame (every
ray of every robot), only the current frame's moved into view.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mh_mujoco.record import Rollout
from mh_mujoco.sim.render import (
    ABSTRACT_RGBA,
    MARKER_Z,
    RAY_RGBA,
    RAY_Z,
    SUBGOAL_RGBA,
    SUBGOAL_SIZE,
    TRAIL_RGBA,
    apply_visual_defaults,
)
from mh_mujoco.viewer.meshes import (
    body_subtree,
    box_mesh,
    cylinder_mesh,
    geom_meshes,
    site_meshes,
)

ROOT = "/rollout"
TRAIL_Z = 0.02  # m above the floor
TRAIL_HIDE = np.array([0.0, 0.0, -1.0e4])  # m: beyond viser's far plane (1000 m) from the arena
TRAIL_THICKNESS = 0.03  # m: about 3 px across at the viewer's first camera on a 4 m arena
RAY_THICKNESS = 0.015  # m


def _rgb(rgba) -> tuple[int, int, int]:
    r, g, b = (int(round(255 * float(c))) for c in rgba[:3])
    return r, g, b


def layer_names(rollout: Rollout) -> list[str]:
    """The toggleable layers of a rollout, in display order."""
    levels = int(rollout.header["num_levels"])
    names = ["arena", "robots", "goals", "trails"]
    for k in range(1, levels):
        names += [f"abstract_{k}", f"subgoals_{k - 1}"]
    if "ray_ends" in rollout.arrays:
        names.append("rays")
    return names


class RolloutScene:
    """Scene nodes of a Rollout under `/rollout` in a viser server (or client) scene.

    Args:
        scene: a viser SceneApi (`server.scene`).
        rollout: the recorded rollout.
        episode: the episode shown first.
    """

    def __init__(self, scene, rollout: Rollout, episode: int = 0):
        self.scene, self.rollout = scene, rollout
        header = rollout.header
        model = apply_visual_defaults(rollout.load_model())  # the colours videos use
        self.num_levels = int(header["num_levels"])
        bounds = rollout.bounds
        extent = float(np.abs(bounds).max()) + 1.0
        robot_bodies: set[int] = set()
        for i in range(int(header["num_robots"])):
            robot_bodies.update(body_subtree(model, int(model.body(f"robot{i}/").id)))
        goal_bodies = {int(b) for b in header["goal_bodies"]}
        self.layers: dict[str, Any] = {
            name: scene.add_frame(f"{ROOT}/{name}", show_axes=False)
            for name in layer_names(rollout)
        }
        self.body_nodes: dict[int, Any] = {}  # moving bodies: body id -> frame node
        first_pos = rollout.arrays["body_pos"][0, 0]
        first_quat = rollout.arrays["body_quat"][0, 0]
        for mesh in geom_meshes(model, plane_extent=extent) + site_meshes(model):
            body = mesh.body
            if body in robot_bodies:
                layer = "robots"
            elif body in goal_bodies:
                layer = "goals"
            else:
                layer = "arena"
            if body not in self.body_nodes:
                name = model.body(body).name or f"body{body}"
                node = scene.add_frame(
                    f"{ROOT}/{layer}/{name.replace('/', '_')}",
                    show_axes=False,
                    position=first_pos[body],
                    wxyz=first_quat[body],
                )
                self.body_nodes[body] = node
            opacity = float(mesh.rgba[3]) if mesh.rgba[3] < 1 else None
            parent = self.body_nodes[body].name
            scene.add_mesh_simple(
                f"{parent}/{mesh.name.replace('/', '_')}",
                mesh.vertices,
                mesh.faces,
                color=_rgb(mesh.rgba),
                opacity=opacity,
                flat_shading=False,
                side="double" if layer == "arena" else "front",
            )
        # static bodies keep their first pose; robots and goals move
        self.moving = sorted(b for b in self.body_nodes if b in robot_bodies or b in goal_bodies)
        radius = float(header["robot_radius"])
        disc_v, disc_f = cylinder_mesh(radius, 0.012)
        box_v, box_f = box_mesh(np.full(3, SUBGOAL_SIZE))
        self.abstract_nodes: list[list] = []
        self.subgoal_nodes: list[list] = []
        for k in range(1, self.num_levels):
            alpha = ABSTRACT_RGBA[3] / k
            self.abstract_nodes.append(
                [
                    scene.add_mesh_simple(
                        f"{ROOT}/abstract_{k}/robot{i}",
                        disc_v,
                        disc_f,
                        color=_rgb(ABSTRACT_RGBA),
                        opacity=alpha,
                        cast_shadow=False,
                    )
                    for i in range(int(header["num_robots"]))
                ]
            )
            self.subgoal_nodes.append(
                [
                    scene.add_mesh_simple(
                        f"{ROOT}/subgoals_{k - 1}/robot{i}", box_v, box_f, color=_rgb(SUBGOAL_RGBA)
                    )
                    for i in range(int(header["num_robots"]))
                ]
            )
        self.trail_nodes: list = []  # node k: every robot's segment from step k to k + 1
        self.ray_nodes: list = []  # node f: every robot's rays at frame f
        self.episode = self.frame = -1
        self.show(episode, 0)

    def body_position(self, body: int) -> np.ndarray:
        """(3,) the current position of a moving body's node."""
        return np.asarray(self.body_nodes[body].position)

    def show(self, episode: int, frame: int) -> None:
        """Pose every node as recorded at `frame` of `episode`."""
        arrays = self.rollout.arrays
        episode = int(np.clip(episode, 0, self.rollout.num_episodes - 1))
        frame = int(np.clip(frame, 0, self.rollout.num_frames - 1))
        positions, quats = arrays["body_pos"][episode, frame], arrays["body_quat"][episode, frame]
        for body in self.moving:
            node = self.body_nodes[body]
            node.position = positions[body].astype(np.float64)
            node.wxyz = quats[body].astype(np.float64)
        for level in range(self.num_levels - 1):
            z = MARKER_Z * (1 + 0.5 * level)
            for i, node in enumerate(self.abstract_nodes[level]):
                x, y = arrays["abstract_xy"][episode, frame, level, i]
                node.position = (float(x), float(y), z)
            for i, node in enumerate(self.subgoal_nodes[level]):
                x, y = arrays["subgoals"][episode, frame, level, i]
                node.position = (float(x), float(y), z + 0.012 + SUBGOAL_SIZE)
        if episode != self.episode:
            self._build_trails(episode)
            self._build_rays(episode)
        for step, node in enumerate(self.trail_nodes):  # viser sends only the changed ones
            node.position = -TRAIL_HIDE if step < frame else (0.0, 0.0, 0.0)
        for shown, node in enumerate(self.ray_nodes):
            node.position = -TRAIL_HIDE if shown == frame else (0.0, 0.0, 0.0)
        self.episode, self.frame = episode, frame

    def _build_rays(self, episode: int) -> None:
        """(Re)create the ray nodes of `episode` (one per frame), all hidden."""
        for node in self.ray_nodes:
            node.remove()
        self.ray_nodes = []
        if "ray_ends" not in self.rollout.arrays:
            return
        ends = self.rollout.arrays["ray_ends"][episode]  # (F, N, R, 2)
        starts = np.broadcast_to(self.rollout.arrays["robot_xy"][episode][:, :, None], ends.shape)
        xy = np.stack((starts, ends), axis=3).reshape(len(ends), -1, 2, 2)  # (F, N R, 2, 2)
        points = np.concatenate((xy, np.full(xy.shape[:-1] + (1,), RAY_Z)), axis=-1) + TRAIL_HIDE
        self.ray_nodes = [
            self.scene.add_line_segments(
                f"{ROOT}/rays/episode{episode}_frame{frame}",
                points[frame].astype(np.float32),
                colors=_rgb(RAY_RGBA),
                thickness=RAY_THICKNESS,
            )
            for frame in range(len(points))
        ]

    def ray_points(self) -> np.ndarray:
        """(N R, 2, 3) the drawn ray segments as they stand in the world (none: (0, 2, 3))."""
        drawn = [
            np.asarray(node.points) + np.asarray(node.position)
            for node in self.ray_nodes
            if np.allclose(node.position, -TRAIL_HIDE)
        ]
        return np.concatenate(drawn) if drawn else np.zeros((0, 2, 3))

    def _build_trails(self, episode: int) -> None:
        """(Re)create the trail nodes of `episode`, all hidden."""
        for node in self.trail_nodes:
            node.remove()
        xy = self.rollout.arrays["robot_xy"][episode]  # (F, N, 2)
        points = np.concatenate((xy, np.full(xy.shape[:-1] + (1,), TRAIL_Z)), axis=-1)
        points = points + TRAIL_HIDE
        segments = np.stack((points[:-1], points[1:]), axis=2).astype(np.float32)  # (F-1, N, 2, 3)
        self.trail_nodes = [
            self.scene.add_line_segments(
                f"{ROOT}/trails/episode{episode}_step{step}",
                segments[step],
                colors=_rgb(TRAIL_RGBA),
                thickness=TRAIL_THICKNESS,
            )
            for step in range(len(segments))
        ]

    def trail_points(self) -> np.ndarray:
        """(S, N, 2, 3) the drawn trail segments as they stand in the world (S = the frame):
        segment s of robot i runs from its position at step s to step s + 1."""
        drawn = [
            np.asarray(node.points) + np.asarray(node.position)
            for node in self.trail_nodes
            if np.allclose(node.position, -TRAIL_HIDE)
        ]
        return np.array(drawn).reshape(-1, self.rollout.arrays["robot_xy"].shape[2], 2, 3)

    def set_visible(self, layer: str, visible: bool) -> None:
        """Show or hide one layer (a name of `layer_names`)."""
        self.layers[layer].visible = visible

    def remove(self) -> None:
        """Remove every node of this rollout from the scene."""
        for node in self.layers.values():
            node.remove()
