"""Offscreen rendering: frames show the scene where the rollout says, the camera frames the
playable bounds, a plain user arena reads well, videos have every frame."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.cli import main
from mh_mujoco.evaluate import run_episodes
from mh_mujoco.policies import RandomPolicy
from mh_mujoco.record import RolloutRecorder, read_rollout, write_rollout
from mh_mujoco.rollout_cli import make_renderer
from mh_mujoco.sim.render import Overlay, overlay_at
from mh_mujoco.task import spread_task

WIDTH, HEIGHT = 320, 240
# A user's arena as docs/ARENAS.md allows it: no <visual>, no lights, no materials, and a floor
# far larger than the 4 m x 4 m bounds.
PLAIN_ARENA = """<mujoco model="plain">
  <worldbody>
    <geom name="floor" type="plane" size="8 8 0.1"/>
    <site name="bounds" type="box" size="2 2 0.001" rgba="0 0 0 0"/>
    <body name="walls">
      <geom name="wall_n" type="box" pos="0 2.05 0.15" size="2.1 0.05 0.15"/>
      <geom name="wall_s" type="box" pos="0 -2.05 0.15" size="2.1 0.05 0.15"/>
      <geom name="wall_e" type="box" pos="2.05 0 0.15" size="0.05 2 0.15"/>
      <geom name="wall_w" type="box" pos="-2.05 0 0.15" size="0.05 2 0.15"/>
    </body>
    <body name="obstacles">
      <geom name="crate" type="box" pos="-0.8 0.6 0.2" size="0.3 0.3 0.2"/>
      <geom name="drum" type="cylinder" pos="0.8 0.4 0.25" size="0.25 0.25"/>
    </body>
  </worldbody>
</mujoco>
"""
# the tops of PLAIN_ARENA's obstacles, and bare floor away from them
PLAIN_TOPS = np.array([[-0.8, 0.6, 0.4], [0.8, 0.4, 0.5]])
PLAIN_FLOOR = np.array([[0.0, -0.5, 0.0], [-1.2, -1.2, 0.0]])


@pytest.fixture(scope="module")
def rollout_path(tmp_path_factory):
    env = mh_mujoco.make_env("spread_mid", num_envs=2, seed=3)
    recorder = RolloutRecorder(env, 2)
    policy = RandomPolicy(np.random.default_rng(3))
    run_episodes(env, recorder.wrap(policy), 2, 3, on_step=recorder.on_step)
    return write_rollout(
        tmp_path_factory.mktemp("render") / "r.rollout.npz",
        recorder.rollout(policy="random", seed=3),
    )


@pytest.fixture(scope="module")
def rollout(rollout_path):
    return read_rollout(rollout_path)


@pytest.fixture(scope="module")
def plain_rollout(tmp_path_factory):
    """One random episode in PLAIN_ARENA (robots start anywhere in the bounds)."""
    root = tmp_path_factory.mktemp("plain")
    (root / "plain.xml").write_text(PLAIN_ARENA)
    task = spread_task(name="plain", arena=str(root / "plain.xml"))
    env = mh_mujoco.make_env(task, num_envs=1, seed=0, flat=True)
    recorder = RolloutRecorder(env, 1)
    policy = RandomPolicy(np.random.default_rng(0))
    run_episodes(env, recorder.wrap(policy), 1, 0, on_step=recorder.on_step)
    return read_rollout(
        write_rollout(root / "plain.rollout.npz", recorder.rollout(policy="random", seed=0))
    )


def _is_robot_blue(pixel: np.ndarray) -> bool:
    r, g, b = (int(c) for c in pixel)
    return b > 90 and b > r + 40 and b > g + 25


def _is_marker_red(pixel: np.ndarray) -> bool:
    r, g, b = (int(c) for c in pixel)
    return r > 110 and r > g + 60 and r > b + 60


def _ring_pixels(renderer, centre: np.ndarray, radius: float, count: int = 12) -> np.ndarray:
    angles = np.linspace(0, 2 * np.pi, count, endpoint=False)
    points = centre + radius * np.stack((np.cos(angles), np.sin(angles), 0 * angles), -1)
    return np.round(renderer.project(points)).astype(int)


def _bounds_in_frame(renderer, bounds: np.ndarray) -> tuple[np.ndarray, float]:
    """The bounds' floor corners in pixels, and the share of the image their polygon covers."""
    (xmin, ymin), (xmax, ymax) = bounds
    corners = np.array([[xmin, ymin, 0], [xmax, ymin, 0], [xmax, ymax, 0], [xmin, ymax, 0]])
    pixels = renderer.project(corners)
    x, y = pixels[:, 0], pixels[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))  # shoelace
    return pixels, area / (renderer.width * renderer.height)


def _renderer(rollout, view: str, width: int = WIDTH, height: int = HEIGHT):
    # the default view is asked for without naming it, as `render` without --view does
    if view == "oblique":
        return make_renderer(rollout, width, height)
    return make_renderer(rollout, width, height, view=view)


@pytest.mark.parametrize("view", ["oblique", "top"])
@pytest.mark.parametrize("arena", ["spread_mid", "plain, large floor"])
def test_camera_frames_the_playable_bounds(rollout, plain_rollout, arena, view):
    """The playable rectangle fills most of the image, whatever the size of the floor: all of
    it is in the frame, it spans nearly the image's full height, and covers over half of it
    (4 m x 4 m bounds in a 4:3 image; the old camera, fitting a sphere round them, gave 0.29)."""
    shown = rollout if arena == "spread_mid" else plain_rollout
    with _renderer(shown, view, 640, 480) as renderer:
        renderer.render(shown.arrays["qpos"][0, 0], shown.arrays["mocap_pos"][0, 0])
        pixels, coverage = _bounds_in_frame(renderer, shown.bounds)
    assert (pixels[:, 0] > 0).all() and (pixels[:, 0] < 640).all(), pixels
    assert (pixels[:, 1] > 0).all() and (pixels[:, 1] < 480).all(), pixels
    assert np.ptp(pixels[:, 1]) >= 0.85 * 480, pixels  # bounded by the height, as 4:3 allows
    assert coverage >= 0.55, (coverage, pixels)
    if view == "top":  # straight down: x runs left to right, y bottom to top, square
        assert pixels[1, 0] > pixels[0, 0] and pixels[3, 1] < pixels[0, 1], pixels
        assert np.ptp(pixels[:, 0]) == pytest.approx(np.ptp(pixels[:, 1]), rel=0.02), pixels


def test_a_plain_user_arena_reads_well(plain_rollout):
    """An arena with no lights and no materials: the floor is lit, not dim, and its obstacles
    stand out from it (MuJoCo's defaults would draw both in the same grey)."""
    a = plain_rollout.arrays
    with make_renderer(plain_rollout, WIDTH, HEIGHT) as renderer:
        image = renderer.render(a["qpos"][0, 0], a["mocap_pos"][0, 0]).astype(float)
        tops = np.round(renderer.project(PLAIN_TOPS)).astype(int)
        floor = np.round(renderer.project(PLAIN_FLOOR)).astype(int)
    robots = a["robot_xy"][0, 0]
    for x, y, _ in np.vstack((PLAIN_TOPS, PLAIN_FLOOR)):  # nothing of a robot in the way
        assert np.min(np.linalg.norm(robots - [x, y], axis=-1)) > 0.3, (x, y, robots)
    floor_rgb = np.array([image[row, col] for col, row in floor])
    assert floor_rgb.mean() >= 110, floor_rgb  # lit: MuJoCo's default headlight gives ~70
    for col, row in tops:
        difference = np.abs(image[row, col] - floor_rgb).sum(axis=1)
        assert difference.min() >= 60, (image[row, col], floor_rgb)


def test_shipped_arena_keeps_its_own_looks(rollout):
    """The defaults fill in only what a file leaves out: the shipped arenas set their lights
    and materials, so the renderer's model keeps them (and the caller's model is untouched)."""
    model = rollout.load_model()
    with make_renderer(rollout, WIDTH, HEIGHT) as renderer:
        np.testing.assert_array_equal(renderer.model.geom_rgba, model.geom_rgba)
        np.testing.assert_array_equal(
            renderer.model.vis.headlight.ambient, model.vis.headlight.ambient
        )


@pytest.mark.parametrize("frame", [0, 20, 40])
def test_robots_are_blue_where_the_rollout_puts_them(rollout, frame):
    a, robots = rollout.arrays, rollout.header["robot_bodies"]
    radius = float(rollout.header["robot_radius"])
    with make_renderer(rollout, WIDTH, HEIGHT) as renderer:
        image = renderer.render(a["qpos"][0, frame], a["mocap_pos"][0, frame])
        assert image.shape == (HEIGHT, WIDTH, 3) and image.std() > 10  # not a blank image
        for body in robots:
            top = a["body_pos"][0, frame, body] + np.array([0, 0, 0.05])  # the disc's top face
            pixels = _ring_pixels(renderer, top, 0.7 * radius)
            blue = [_is_robot_blue(image[row, col]) for col, row in pixels]
            assert sum(blue) >= 7, (body, [image[row, col] for col, row in pixels])
        # and somewhere with no robot is not robot-blue: the arena centre's obstacle-free floor
        far = _ring_pixels(renderer, np.array([0.0, -0.6, 0.0]), 0.02, count=4)
        if np.min(np.linalg.norm(a["robot_xy"][0, frame] - [0, -0.6], axis=-1)) > 3 * radius:
            assert not any(_is_robot_blue(image[row, col]) for col, row in far)


def test_overlays_draw_subgoal_markers(rollout):
    a = rollout.arrays
    frame = 12
    with make_renderer(rollout, WIDTH, HEIGHT) as renderer:
        plain = renderer.render(a["qpos"][0, frame], a["mocap_pos"][0, frame], Overlay())
        decorated = renderer.render(
            a["qpos"][0, frame], a["mocap_pos"][0, frame], overlay_at(a, 0, frame, trail=5)
        )
        from mh_mujoco.sim.render import MARKER_Z, SUBGOAL_SIZE

        subgoals = a["subgoals"][0, frame, 0]
        marker = np.column_stack(
            (subgoals, np.full(len(subgoals), MARKER_Z + 0.012 + SUBGOAL_SIZE))
        )
        pixels = np.round(renderer.project(marker)).astype(int)
    assert not np.array_equal(plain, decorated)
    red = [_is_marker_red(decorated[row, col]) for col, row in pixels]
    assert sum(red) >= len(red) - 1, [decorated[row, col] for col, row in pixels]
    assert not any(_is_marker_red(plain[row, col]) for col, row in pixels)


def test_video_has_every_frame(rollout_path, tmp_path, capsys):
    out = tmp_path / "video.mp4"
    assert (
        main(
            [
                "render",
                str(rollout_path),
                "--out",
                str(out),
                "--width",
                "160",
                "--height",
                "120",
                "--episode",
                "1",
            ]
        )
        == 0
    )
    frames = iio.imread(out, plugin="pyav") if _has_pyav() else _ffmpeg_frames(out)
    assert len(frames) == 41
    assert frames[0].shape == (120, 160, 3) and frames[-1].std() > 10
    gif = tmp_path / "video.gif"
    assert (
        main(
            [
                "render",
                str(rollout_path),
                "--out",
                str(gif),
                "--width",
                "96",
                "--height",
                "72",
                "--view",
                "top",
            ]
        )
        == 0
    )
    assert len(iio.imread(gif, index=None)) == 2 * 41
    assert "82 frames" in capsys.readouterr().out


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path) -> list[np.ndarray]:
    import imageio.v2 as imageio

    with imageio.get_reader(path, format="FFMPEG") as reader:
        return [frame for frame in reader]


def test_snapshot_strip(rollout_path, rollout, tmp_path):
    out = tmp_path / "strip.png"
    assert (
        main(
            [
                "render",
                str(rollout_path),
                "--frames",
                "0,10,40",
                "--out",
                str(out),
                "--width",
                "160",
                "--height",
                "120",
            ]
        )
        == 0
    )
    strip = iio.imread(out)
    assert strip.shape[0] == 120 and strip.shape[1] == 3 * 160 + 2 * 6
    panels = [strip[:, i * 166 : i * 166 + 160] for i in range(3)]
    assert not np.array_equal(panels[0], panels[2])  # the robots moved between steps 0 and 40
    for panel in panels:  # each panel shows the robots
        blue = np.array([[_is_robot_blue(px) for px in row] for row in panel[::2, ::2]])
        assert blue.sum() >= 6, blue.sum()


def test_live_video_while_recording(tmp_path):
    out, video = tmp_path / "live.rollout.npz", tmp_path / "live.mp4"
    assert (
        main(
            [
                "rollout",
                "spread_low",
                "--policy",
                "random",
                "--episodes",
                "2",
                "--out",
                str(out),
                "--video",
                str(video),
                "--width",
                "96",
                "--height",
                "64",
            ]
        )
        == 0
    )
    assert len(_ffmpeg_frames(video)) == 2 * (read_rollout(out).num_frames)


def _arena_preview():
    """tools/arena_preview.py as a module (tools/ is not a package)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "tools" / "arena_preview.py"
    spec = importlib.util.spec_from_file_location("arena_preview", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_arena_preview_shows_the_whole_arena():
    """The preview's render shows mid.xml whole: its walls along all four sides of the image
    and each of its 4 obstacles as a rock-coloured blob where the obstacle stands (the old
    render showed a close-up of the middle pillar only)."""
    from scipy import ndimage

    from mh_mujoco.sim.arena import load_arena
    from mh_mujoco.task import ARENAS_DIR

    size, path = 160, ARENAS_DIR / "mid.xml"
    image = _arena_preview().render_top_down(path, size).astype(int)
    assert image.shape == (size, size, 3)
    dark = image.max(axis=-1) < 45  # the walls (rgba 0.25 0.27 0.3)
    for side in (dark[:3], dark[-3:], dark[:, :3], dark[:, -3:]):
        assert side.mean() > 0.9, side.mean()
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    labels, count = ndimage.label((r >= b + 12) & (r >= g + 4))  # the rock material's brown
    arena = load_arena(path)
    assert count == len(arena.obstacle_footprints), count
    # image (column, row) -> world xy, the bounds filling about 94 % of the image
    centre, span = arena.bounds.mean(axis=0), np.ptp(arena.bounds, axis=0).max() / 0.94
    blobs = np.array(ndimage.center_of_mass(labels > 0, labels, range(1, count + 1)))
    world = centre + (blobs[:, ::-1] - size / 2) * [1, -1] * span / size
    for footprint in arena.obstacle_footprints:
        nearest = np.min(np.linalg.norm(world - footprint.mean(axis=0), axis=-1))
        assert nearest < 0.25, (footprint.mean(axis=0), world)
