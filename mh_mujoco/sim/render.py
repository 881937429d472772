"""Offscreen rendering of a compiled scene with the paper's colours (EGL without a display).

Robots are blue (their model colours), goals green boxes (the scene's mocap markers), abstract
robots red translucent discs, subgoals red markers, trails thin blue segments. Overlays are
added to `mujoco.Renderer.scene` as mjv geoms after `update_scene`; nothing is recompiled.
The renderer takes qpos / mocap poses and overlay arrays, never a live env.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import mujoco
import numpy as np

ROBOT_RGBA = (0.15, 0.35, 0.85, 1.0)
ABSTRACT_RGBA = (0.9, 0.12, 0.1, 0.35)
SUBGOAL_RGBA = (0.85, 0.05, 0.05, 1.0)
TRAIL_RGBA = (0.1, 0.25, 0.75, 1.0)
RAY_RGBA = (0.95, 0.75, 0.1, 1.0)  # range-sensor rays: amber, apart from trails and subgoals
RAY_Z = 0.07  # m: rays are drawn about where they are cast (sim/rays.py SENSOR_HEIGHT)
ABSTRACT_HEIGHT = 0.012  # m, half-height of an abstract robot's disc
SUBGOAL_SIZE = 0.035  # m, half side of a subgoal marker
MARKER_Z = 0.14  # m, height of subgoal markers and abstract discs above the floor
VIDEO_SUFFIXES = (".mp4", ".gif")


@dataclass
class Overlay:
    """What is drawn on top of the model for one frame (L = K-1 abstract levels, N robots).

    Attributes:
        abstract_xy: (L, N, 2) abstract robots' positions, level 1 first.
        subgoals: (L, N, 2) subgoals of levels 0..L-1.
        trails: (N, S, 2) recent robot positions, oldest first (S >= 2 to draw), or None.
        rays: (N, R, 2, 2) each range-sensor ray's start and end xy, or None.
    """

    abstract_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    subgoals: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    trails: np.ndarray | None = None
    rays: np.ndarray | None = None


VIEWS = {"oblique": -75.0, "top": -90.0}
"""Camera elevation (degrees) of each named view: `top` looks straight down (paper Fig. 7)."""
FRAME_HEIGHT = 0.2  # m: what stands on the bounds (robots, goal markers) is kept in view too
FRAME_MARGIN = 0.03  # fraction of the image kept free around the framed bounds
DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # MuJoCo's geom colour when the file gives none
OBSTACLE_RGBA = (0.75, 0.45, 0.2, 1.0)  # an uncoloured obstacle: the shipped barriers
WALL_RGBA = (0.25, 0.27, 0.3, 1.0)  # an uncoloured wall: the shipped arenas' wall
HEADLIGHT = {"ambient": 0.4, "diffuse": 0.5, "specular": 0.1}  # for arenas with no lights


def _camera_axes(elevation: float, azimuth: float) -> tuple[np.ndarray, ...]:
    """(forward, right, up) unit vectors of a MuJoCo free camera (angles in degrees)."""
    el, az = math.radians(elevation), math.radians(azimuth)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    return forward, np.cross(forward, up), up


def _frame_points(bounds: np.ndarray) -> np.ndarray:
    """(8, 3) corners of the playable rectangle on the floor and FRAME_HEIGHT above it."""
    (xmin, ymin), (xmax, ymax) = bounds
    corners = [(x, y) for x in (xmin, xmax) for y in (ymin, ymax)]
    return np.array([(x, y, z) for z in (0.0, FRAME_HEIGHT) for x, y in corners])


def arena_camera(
    bounds: np.ndarray,
    aspect: float,
    *,
    fovy_deg: float = 45.0,
    elevation: float = VIEWS["oblique"],
    azimuth: float = 90.0,
    margin: float = FRAME_MARGIN,
) -> mujoco.MjvCamera:
    """A free camera whose image the playable rectangle fills, `margin` of it left free.

    The distance is the smallest at which every corner of the bounds (on the floor and
    FRAME_HEIGHT above it) projects inside the image, and the look-at point is moved so
    that they project centred: the floor beyond the bounds plays no part.

    Args:
        bounds: (2, 2) [[xmin, ymin], [xmax, ymax]].
        aspect: image width / height.
        fovy_deg: the model's vertical field of view.
        elevation: degrees (-90: straight down; see VIEWS).
        azimuth: degrees (90: looking along +y, so x runs left to right).
        margin: fraction of the image's half-width and half-height left around the bounds.
    """
    bounds = np.asarray(bounds, dtype=np.float64)
    points = _frame_points(bounds)
    forward, right, up = _camera_axes(elevation, azimuth)
    tan_v = math.tan(math.radians(fovy_deg) / 2) * (1 - margin)
    tan_h = math.tan(math.radians(fovy_deg) / 2) * aspect * (1 - margin)
    lookat = np.array([*bounds.mean(axis=0), 0.0])
    for _ in range(12):  # fit the distance, then centre the projection; converges in a few
        offset = points - lookat
        across, along, depth0 = offset @ right, offset @ up, offset @ forward
        # a point fits when |across| <= tan_h * depth and |along| <= tan_v * depth
        distance = float(np.max(np.maximum(np.abs(across) / tan_h, np.abs(along) / tan_v) - depth0))
        depth = depth0 + distance
        u, v = across / depth, along / depth
        shift_u, shift_v = (u.max() + u.min()) / 2, (v.max() + v.min()) / 2
        if max(abs(shift_u), abs(shift_v)) < 1e-6:
            break
        lookat = lookat + distance * (shift_u * right + shift_v * up)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = lookat
    camera.distance = distance
    camera.elevation, camera.azimuth = elevation, azimuth
    return camera


def _subtree_geoms(model: mujoco.MjModel, body_name: str) -> np.ndarray:
    """Geom ids in the subtree of the body `body_name` (empty when there is none)."""
    try:
        root = model.body(body_name).id
    except KeyError:
        return np.zeros(0, dtype=np.int64)
    inside = np.zeros(model.nbody, dtype=bool)
    inside[root] = True
    for body in range(root + 1, model.nbody):  # a child's id is above its parent's
        inside[body] = inside[model.body_parentid[body]]
    return np.flatnonzero(inside[model.geom_bodyid])


def apply_visual_defaults(model: mujoco.MjModel) -> mujoco.MjModel:
    """Give an arena that sets no looks of its own some that read well; returns `model`.

    In place, and only what the file leaves at MuJoCo's defaults: with no `<light>` and the
    default headlight, a brighter headlight; obstacle and wall geoms with neither a material
    nor an rgba get the shipped arenas' rock and wall colours (not the floor's grey). The
    shipped arenas set all of these, so they look as they are.
    """
    headlight = model.vis.headlight
    default_headlight = np.allclose(headlight.ambient, 0.1) and np.allclose(headlight.diffuse, 0.4)
    if model.nlight == 0 and default_headlight:
        for name, value in HEADLIGHT.items():
            getattr(headlight, name)[:] = value
    for body, rgba in (("obstacles", OBSTACLE_RGBA), ("walls", WALL_RGBA)):
        geoms = _subtree_geoms(model, body)
        plain = (model.geom_matid[geoms] < 0) & np.all(
            np.isclose(model.geom_rgba[geoms], DEFAULT_RGBA), axis=1
        )
        model.geom_rgba[geoms[plain]] = rgba
    return model


class SceneRenderer:
    """Renders frames of one compiled scene; call `close()` (or use `with`) when done.

    Args:
        model: the compiled scene (copied; `apply_visual_defaults` is applied to the copy).
        bounds: (2, 2) playable rectangle the camera frames.
        width, height: image size in pixels (16..4096).
        robot_radius: m, of the abstract robots' discs.
        view: a key of VIEWS: `oblique` (75 degrees down) or `top` (straight down).
        shadows: render shadows (about 3x slower).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        bounds: np.ndarray,
        *,
        width: int = 640,
        height: int = 480,
        robot_radius: float = 0.1,
        view: str = "oblique",
        shadows: bool = False,
    ):
        if width < 16 or height < 16 or width > 4096 or height > 4096:
            raise ValueError(f"image size must be 16..4096 pixels, got {width}x{height}")
        if view not in VIEWS:
            raise ValueError(f"unknown view {view!r}; valid: {', '.join(VIEWS)}")
        model = apply_visual_defaults(copy.copy(model))  # the caller's model stays as it is
        self.model, self.width, self.height = model, width, height
        self.robot_radius, self.shadows = robot_radius, shadows
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self.data = mujoco.MjData(model)
        self.renderer = mujoco.Renderer(model, height=height, width=width, max_geom=10000)
        self.camera = arena_camera(
            bounds, width / height, fovy_deg=float(model.vis.global_.fovy), elevation=VIEWS[view]
        )
        self.option = mujoco.MjvOption()
        self._identity = np.eye(3).reshape(-1)

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Free the GL context."""
        self.renderer.close()

    def _add(self, kind: int, size, pos, rgba, emission: float = 0.4) -> None:
        """A decoration geom (it glows a little, so its colour reads under any lighting)."""
        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom,
            kind,
            np.asarray(size, np.float64),
            np.asarray(pos, np.float64),
            self._identity,
            np.asarray(rgba, np.float32),
        )
        geom.emission = emission
        scene.ngeom += 1

    def _add_segment(self, start, end, width: float, rgba) -> None:
        """A line of `width` pixels from `start` to `end` (world, m)."""
        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom or np.allclose(start, end):
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom,
            mujoco.mjtGeom.mjGEOM_LINE,
            np.zeros(3),
            np.zeros(3),
            self._identity,
            np.asarray(rgba, np.float32),
        )
        mujoco.mjv_connector(
            geom,
            mujoco.mjtGeom.mjGEOM_LINE,
            width,
            np.asarray(start, np.float64),
            np.asarray(end, np.float64),
        )
        scene.ngeom += 1

    def _decorate(self, overlay: Overlay) -> None:
        levels = len(overlay.abstract_xy)
        for level in range(levels):
            alpha = ABSTRACT_RGBA[3] / (1 + level)
            z = MARKER_Z * (1 + 0.5 * level)
            for x, y in overlay.abstract_xy[level]:
                self._add(
                    mujoco.mjtGeom.mjGEOM_CYLINDER,
                    (self.robot_radius, ABSTRACT_HEIGHT, 0),
                    (x, y, z),
                    ABSTRACT_RGBA[:3] + (alpha,),
                )
        for level in range(len(overlay.subgoals)):
            z = MARKER_Z * (1 + 0.5 * level) + ABSTRACT_HEIGHT + SUBGOAL_SIZE
            for x, y in overlay.subgoals[level]:
                self._add(mujoco.mjtGeom.mjGEOM_BOX, (SUBGOAL_SIZE,) * 3, (x, y, z), SUBGOAL_RGBA)
        if overlay.trails is not None and overlay.trails.shape[1] >= 2:
            z = 0.02
            for trail in overlay.trails:
                for a, b in zip(trail[:-1], trail[1:], strict=True):
                    self._add_segment((a[0], a[1], z), (b[0], b[1], z), 3.0, TRAIL_RGBA)
        if overlay.rays is not None:
            for a, b in overlay.rays.reshape(-1, 2, 2):
                self._add_segment((a[0], a[1], RAY_Z), (b[0], b[1], RAY_Z), 2.0, RAY_RGBA)

    def render(
        self, qpos: np.ndarray, mocap_pos: np.ndarray, overlay: Overlay | None = None
    ) -> np.ndarray:
        """One frame.

        Args:
            qpos: (nq,) joint positions.
            mocap_pos: (nmocap, 3) mocap body positions (the goal markers).
            overlay: abstract robots, subgoals and trails to draw, or None.
        Returns:
            (height, width, 3) uint8 RGB.
        """
        self.data.qpos[:] = qpos
        self.data.mocap_pos[:] = mocap_pos
        mujoco.mj_kinematics(self.model, self.data)
        self.renderer.update_scene(self.data, self.camera, self.option)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        if overlay is not None:
            self._decorate(overlay)
        return self.renderer.render().copy()

    def project(self, points: np.ndarray) -> np.ndarray:
        """(P, 3) world points -> (P, 2) pixel (column, row) of the last rendered frame."""
        gl = self.renderer.scene.camera[0]
        forward, up = np.asarray(gl.forward), np.asarray(gl.up)
        right = np.cross(forward, up)
        delta = np.asarray(points, np.float64) - np.asarray(gl.pos)
        depth = delta @ forward
        x = gl.frustum_near * (delta @ right) / depth
        y = gl.frustum_near * (delta @ up) / depth
        halfwidth = 0.5 * (self.width / self.height) * (gl.frustum_top - gl.frustum_bottom)
        left = gl.frustum_center - halfwidth
        column = (x - left) / (2 * halfwidth) * self.width
        row = (gl.frustum_top - y) / (gl.frustum_top - gl.frustum_bottom) * self.height
        return np.stack((column, row), axis=-1)


# -- rollout-shaped arrays (leading dims (E, F, ...), see docs/FORMATS.md) -> frames
def overlay_at(
    arrays: dict[str, np.ndarray], episode: int, frame: int, trail: int, rays: bool = False
):
    """The render Overlay of one frame: abstract robots, subgoals, the last `trail` positions,
    and with `rays` the range-sensor rays (when the arrays hold them)."""
    trails = None
    if trail > 0 and frame > 0:
        trails = arrays["robot_xy"][episode, max(0, frame - trail) : frame + 1].transpose(1, 0, 2)
    segments = None
    if rays and "ray_ends" in arrays:
        ends = arrays["ray_ends"][episode, frame]  # (N, R, 2)
        starts = np.broadcast_to(arrays["robot_xy"][episode, frame][:, None], ends.shape)
        segments = np.stack((starts, ends), axis=2)
    return Overlay(
        arrays["abstract_xy"][episode, frame], arrays["subgoals"][episode, frame], trails, segments
    )


def render_episodes(
    arrays: dict[str, np.ndarray], episodes, renderer, writer, trail: int, rays: bool = False
) -> int:
    """Append every frame of `episodes` (rows of rollout-shaped `arrays`) to a VideoWriter,
    with the range-sensor rays drawn when `rays` (and the arrays hold them).

    Returns the writer's frame count.
    """
    for episode in episodes:
        for frame in range(arrays["qpos"].shape[1]):
            qpos, mocap = arrays["qpos"][episode, frame], arrays["mocap_pos"][episode, frame]
            overlay = overlay_at(arrays, episode, frame, trail, rays)
            writer.append(renderer.render(qpos, mocap, overlay))
    return writer.frames


def label_image(image: np.ndarray, text: str) -> np.ndarray:
    """A copy of an (H, W, 3) uint8 image with `text` in white on a dark box, top left."""
    from PIL import Image, ImageDraw, ImageFont

    canvas = Image.fromarray(image)
    draw = ImageDraw.Draw(canvas)
    font = ImageFont.load_default(size=max(10, image.shape[0] // 18))
    left, top, right, bottom = draw.textbbox((6, 4), text, font=font)
    draw.rectangle((left - 3, top - 2, right + 3, bottom + 2), fill=(20, 20, 20))
    draw.text((6, 4), text, fill=(255, 255, 255), font=font)
    return np.asarray(canvas)


def render_strip(
    arrays: dict[str, np.ndarray],
    renderer: SceneRenderer,
    episode: int,
    frames: list[int],
    *,
    trail: int,
    dt: float,
    gap: int = 6,
    rays: bool = False,
) -> np.ndarray:
    """(H, F W + (F-1) gap, 3) uint8: the chosen frames side by side (paper Fig. 7 style),
    each labelled with its step and time (`dt` seconds per step); `rays` draws the rays."""
    images = [
        label_image(
            renderer.render(
                arrays["qpos"][episode, f],
                arrays["mocap_pos"][episode, f],
                overlay_at(arrays, episode, f, trail, rays),
            ),
            f"step {f}  t = {f * dt:.1f} s",
        )
        for f in frames
    ]
    spacer = np.full((images[0].shape[0], gap, 3), 255, np.uint8)
    parts = [images[0]]
    for image in images[1:]:
        parts += [spacer, image]
    return np.concatenate(parts, axis=1)


def check_video_path(path: str | Path) -> str:
    """The suffix of a video path (.mp4 or .gif); ValueError for another one."""
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"unknown video extension {suffix or '(none)'!r}; valid: .mp4, .gif")
    return suffix


class VideoWriter:
    """Appends (H, W, 3) uint8 frames to an .mp4 (imageio-ffmpeg, H.264) or .gif file."""

    def __init__(self, path: str | Path, fps: float):
        self.path, self.fps = Path(path), float(fps)
        self.suffix = check_video_path(path)
        self.frames = 0
        self._gif: list[np.ndarray] = []
        self._writer: Any = None  # an imageio ffmpeg writer, opened on the first frame

    def append(self, frame: np.ndarray) -> None:
        """Add one frame."""
        if self.suffix == ".gif":
            self._gif.append(frame)
        else:
            if self._writer is None:
                import imageio.v2 as imageio

                self._writer = imageio.get_writer(
                    self.path,
                    format="FFMPEG",
                    fps=self.fps,
                    codec="libx264",
                    quality=8,
                    macro_block_size=2,
                    pixelformat="yuv420p",
                    ffmpeg_log_level="error",
                )
            self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        if self.suffix == ".gif" and self._gif:
            import imageio.v3 as iio

            iio.imwrite(
                self.path, np.stack(self._gif), extension=".gif", duration=1000.0 / self.fps, loop=0
            )
        elif self._writer is not None:
            self._writer.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
