"""Offscreen rendering: frames show the scene where the rollout says, videos have every frame."""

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
from mh_mujoco.sim.render import Overlay, arena_camera, overlay_at

WIDTH, HEIGHT = 320, 240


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


def test_camera_frames_the_whole_arena(rollout):
    with make_renderer(rollout, WIDTH, HEIGHT) as renderer:
        renderer.render(rollout.arrays["qpos"][0, 0], rollout.arrays["mocap_pos"][0, 0])
        (xmin, ymin), (xmax, ymax) = rollout.bounds
        corners = np.array([[xmin, ymin, 0], [xmax, ymin, 0], [xmax, ymax, 0], [xmin, ymax, 0]])
        pixels = renderer.project(corners)
    assert (pixels[:, 0] > 0).all() and (pixels[:, 0] < WIDTH).all()
    assert (pixels[:, 1] > 0).all() and (pixels[:, 1] < HEIGHT).all()
    camera = arena_camera(rollout.bounds, 4 / 3)
    assert camera.distance > 0 and camera.elevation < 0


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
        main(["render", str(rollout_path), "--out", str(gif), "--width", "96", "--height", "72"])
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
