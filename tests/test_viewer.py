"""The viser viewer, server side: meshes from the model, the slider moves the robots, layers,
playback, browsing a directory, and the standalone HTML export."""

from __future__ import annotations

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.cli import main
from mh_mujoco.errors import UserError
from mh_mujoco.evaluate import run_episodes
from mh_mujoco.policies import RandomPolicy
from mh_mujoco.record import RolloutRecorder, write_rollout
from mh_mujoco.viewer.app import ViewerApp
from mh_mujoco.viewer.meshes import (
    box_mesh,
    capsule_mesh,
    cylinder_mesh,
    geom_meshes,
    sphere_mesh,
)


def _volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = (vertices[faces[:, i]].astype(np.float64) for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


@pytest.fixture(scope="module")
def rollouts(tmp_path_factory):
    """A directory with two rollouts (hierarchical and flat) and a foreign npz."""
    root = tmp_path_factory.mktemp("view")
    paths = []
    for name, flat in (("hier", False), ("flat", True)):
        env = mh_mujoco.make_env("spread_low", num_envs=2, seed=1, flat=flat)
        recorder = RolloutRecorder(env, 2)
        run_episodes(
            env,
            recorder.wrap(RandomPolicy(np.random.default_rng(1))),
            2,
            1,
            on_step=recorder.on_step,
        )
        (root / name).mkdir()
        paths.append(
            write_rollout(
                root / name / f"{name}.rollout.npz", recorder.rollout(policy="random", seed=1)
            )
        )
    np.savez(root / "other.npz", x=np.zeros(2))
    return root, paths


@pytest.fixture()
def app(rollouts):
    viewer = ViewerApp(rollouts[0], port=0, verbose=False)
    yield viewer
    viewer.close()


def test_primitive_meshes_are_closed_and_face_outwards():
    cases = {
        "box": (box_mesh([0.1, 0.2, 0.3]), 8 * 0.1 * 0.2 * 0.3),
        "sphere": (sphere_mesh([0.5] * 3), 4 / 3 * np.pi * 0.125),
        "capsule": (capsule_mesh(0.1, 0.2), np.pi * 0.01 * 0.4 + 4 / 3 * np.pi * 0.001),
        "cylinder": (cylinder_mesh(0.1, 0.05), np.pi * 0.01 * 0.1),
    }
    for name, ((vertices, faces), exact) in cases.items():
        assert _volume(vertices, faces) == pytest.approx(exact, rel=0.08), name


def test_model_geoms_become_meshes(rollouts):
    from mh_mujoco.record import read_rollout

    rollout = read_rollout(rollouts[1][0])
    model = rollout.load_model()
    meshes = {m.name: m for m in geom_meshes(model)}
    assert "floor" in meshes and "robot0/disc" in meshes and "goal0" in meshes
    for mesh in meshes.values():
        assert mesh.faces.max() < len(mesh.vertices) and np.isfinite(mesh.vertices).all()
    disc = meshes["robot0/disc"]
    assert _volume(disc.vertices, disc.faces) == pytest.approx(np.pi * 0.1**2 * 0.1, rel=0.05)
    assert disc.rgba[2] > disc.rgba[0]  # robots are blue
    # an obstacle mesh keeps MuJoCo's vertices
    obstacle = [m for m in meshes.values() if model.geom_type[m.geom] == 7]
    for mesh in obstacle:
        data_id = model.geom_dataid[mesh.geom]
        assert len(mesh.vertices) == model.mesh_vertnum[data_id]
        assert _volume(mesh.vertices, mesh.faces) > 0


def test_slider_moves_the_robots_to_the_recorded_poses(app):
    assert set(app.files) == {"flat/flat.rollout.npz", "hier/hier.rollout.npz"}  # no foreign npz
    app.rollout_menu.value = "hier/hier.rollout.npz"
    rollout, scene = app.rollout, app.rollout_scene
    body = rollout.header["robot_bodies"][1]
    for frame in (0, 17, rollout.num_frames - 1):
        app.step_slider.value = frame
        np.testing.assert_allclose(
            scene.body_position(body), rollout.arrays["body_pos"][0, frame, body], atol=1e-6
        )
        assert f"step {frame} /" in app.panel.content
    app.episode_slider.value = 1
    np.testing.assert_allclose(
        scene.body_position(body), rollout.arrays["body_pos"][1, -1, body], atol=1e-6
    )
    # abstract robots and subgoals follow the recorded level-1 positions
    xy = rollout.arrays["abstract_xy"][1, -1, 0, 2]
    np.testing.assert_allclose(np.asarray(scene.abstract_nodes[0][2].position)[:2], xy, atol=1e-6)
    assert "coverage" in app.panel.content and "reward/level1" in app.panel.content
    # each robot's trail runs through its recorded positions up to the shown step, no further
    for frame in (rollout.num_frames - 1, 9, 0):
        app.step_slider.value = frame
        drawn = scene.trail_points()  # (S, N, 2, 3)
        assert drawn.shape[0] == frame
        path = rollout.arrays["robot_xy"][1, : frame + 1]  # (frame + 1, N, 2)
        np.testing.assert_allclose(drawn[:, :, 0, :2], path[:-1], atol=1e-3)
        np.testing.assert_allclose(drawn[:, :, 1, :2], path[1:], atol=1e-3)


def test_layers_toggle_and_playback(app):
    app.rollout_menu.value = "hier/hier.rollout.npz"
    assert set(app.layer_boxes) == {
        "arena",
        "robots",
        "goals",
        "trails",
        "abstract_1",
        "subgoals_0",
    }
    app.layer_boxes["robots"].value = False
    assert app.rollout_scene.layers["robots"].visible is False
    app.layer_boxes["robots"].value = True
    assert app.rollout_scene.layers["robots"].visible is True
    last = app.rollout.num_frames - 1
    app.step_slider.value = last
    app.loop.value = True
    app.step_forward()
    assert app.step_slider.value == 0  # loops back
    app.step_slider.value = last
    app.loop.value = False
    app.play.value = True
    app.step_forward()
    assert app.step_slider.value == last and app.play.value is False  # stops at the end
    app.step_slider.value = 0
    app.speed.value = "4x"
    app.play.value = True
    import time

    deadline = time.time() + 5
    while app.step_slider.value < 3 and time.time() < deadline:
        time.sleep(0.05)
    app.play.value = False
    assert app.step_slider.value >= 3  # the player thread advanced the timeline


def test_flat_rollout_has_no_abstract_layers(app):
    app.rollout_menu.value = "flat/flat.rollout.npz"
    assert set(app.layer_boxes) == {"arena", "robots", "goals", "trails"}
    app.rollout_menu.value = "../outside.npz"  # not offered: refused, nothing read
    assert app.rollout.path.name == "flat.rollout.npz"


def test_refusals(rollouts, tmp_path):
    with pytest.raises(UserError, match="no rollout files"):
        ViewerApp(tmp_path, port=0, verbose=False)
    bad = tmp_path / "bad.rollout.npz"
    bad.write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(UserError, match="truncated or corrupt"):
        ViewerApp(bad, port=0, verbose=False)


def page_recording(html: str) -> tuple[float, list[tuple[float, dict]]]:
    """(duration s, [(time s, message)]) of the recording in an exported page, its binary
    arrays decoded (viser 1.1's format: base64 of a size-prefixed zstd frame holding a
    length-prefixed msgpack payload, then the arrays, each 8-byte aligned)."""
    import base64
    import re

    import msgspec
    import zstandard

    data = base64.b64decode(re.search(r'__VISER_EMBED_DATA__="([^"]+)"', html).group(1))
    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    length = int.from_bytes(inner[:8], "little")
    payload = msgspec.msgpack.decode(inner[8 : 8 + length])
    buffers, offset = [], 8 + length
    for nbytes in payload["binaryBufferLengths"]:
        offset += -offset % 8
        buffers.append(inner[offset : offset + nbytes])
        offset += nbytes

    def decode(value):
        if isinstance(value, dict) and "__binary_index" in value and "dtype" in value:
            return np.frombuffer(buffers[value["__binary_index"]], dtype=value["dtype"])
        if isinstance(value, dict):
            return {key: decode(item) for key, item in value.items()}
        return value

    return payload["durationSeconds"], [(t, decode(m)) for t, m in payload["messages"]]


class PageState:
    """Scene nodes as a page's player leaves them after the messages up to some time: each
    node's position and its line segments' points (None for other nodes)."""

    def __init__(self) -> None:
        self.position: dict[str, np.ndarray] = {}
        self.points: dict[str, np.ndarray | None] = {}

    def apply(self, message: dict) -> None:
        kind, name = message["type"], message.get("name")
        if kind == "SetPositionMessage":
            self.position[name] = np.asarray(message["position"], float)
        elif kind == "RemoveSceneNodeMessage":
            self.points.pop(name, None)
            self.position.pop(name, None)
        elif kind.endswith("Message") and "props" in message:  # a node's (re)creation
            points = message["props"].get("points") if kind == "LineSegmentsMessage" else None
            self.points[name] = None if points is None else points.reshape(-1, 2, 3)
        elif kind == "SceneNodeUpdateMessage" and "points" in message["updates"]:
            self.points[name] = np.asarray(message["updates"]["points"]).reshape(-1, 2, 3)

    def drawn_segments(self, bounds: np.ndarray) -> np.ndarray:
        """(S, 2, 3) line segments (world, m) drawn over the arena (within 1 m of its floor)."""
        drawn = [
            points + self.position.get(name, np.zeros(3))
            for name, points in self.points.items()
            if points is not None
        ]
        segments = np.concatenate(drawn) if drawn else np.zeros((0, 2, 3))
        near = (np.abs(segments[..., 2]) < 1.0) & np.all(
            (segments[..., :2] > bounds[0] - 1) & (segments[..., :2] < bounds[1] + 1), axis=-1
        )
        return segments[near.all(axis=1)]


def _sorted_rows(segments: np.ndarray) -> np.ndarray:
    rows = np.round(segments.reshape(len(segments), 6), 3)
    return rows[np.lexsort(rows.T[::-1])]


def test_exported_page_moves_robots_and_trails_on_one_clock(rollouts, tmp_path):
    """At every step's time on the page's clock the recording has each robot where the rollout
    has it at that step, and its trail drawn along its path up to there, ending at the robot.

    And every change after the first frame is a pose: viser's client applies pose updates in
    the frame that receives them, but property updates (a line's new points) only after a
    React re-render, later on a slow client; trails updated by their points ran behind the
    robots (in Chromium: robots mid-route and trails at the goals)."""
    from mh_mujoco.record import read_rollout
    from mh_mujoco.viewer.export import export_html

    rollout, episode = read_rollout(rollouts[1][1]), 1
    dt = float(rollout.header["control_dt"])
    duration, messages = page_recording(
        export_html(rollout, tmp_path / "p.html", episode).read_text()
    )
    assert duration == pytest.approx(rollout.num_frames * dt)  # step k shows in [k dt, (k+1) dt)
    later = {m["type"] for t, m in messages if t > 1e-9}
    assert later <= {"SetPositionMessage", "SetOrientationMessage"}, later
    model = rollout.load_model()
    robots = [
        "/rollout/robots/" + model.body(int(b)).name.replace("/", "_")
        for b in rollout.header["robot_bodies"]
    ]
    state, index, xy = PageState(), 0, rollout.arrays["robot_xy"][episode]
    for frame in range(rollout.num_frames):
        while index < len(messages) and messages[index][0] <= frame * dt + 1e-9:
            state.apply(messages[index][1])
            index += 1
        shown = np.array([state.position[name][:2] for name in robots])
        np.testing.assert_allclose(shown, xy[frame], atol=1e-5, err_msg=f"robots at {frame}")
        path = np.concatenate((xy[:frame], xy[1 : frame + 1]), axis=-1)  # (frame, N, 4)
        expected = np.concatenate(
            (path.reshape(-1, 2, 2), np.zeros((len(path) * len(robots), 2, 1))), axis=-1
        )
        drawn = state.drawn_segments(rollout.bounds)
        drawn[..., 2] = 0.0  # the trails' height above the floor is not the point
        assert len(drawn) == len(expected), (frame, len(drawn), len(expected))
        np.testing.assert_allclose(
            _sorted_rows(drawn), _sorted_rows(expected), atol=2e-3, err_msg=f"trails at {frame}"
        )


def test_export_standalone_html(rollouts, tmp_path, capsys):
    out = tmp_path / "page.html"
    assert main(["view", str(rollouts[1][0]), "--export", str(out)]) == 0
    html = out.read_text()
    assert html.startswith("<!doctype html>") and "__VISER_EMBED_DATA__" in html
    assert "http://" not in html.split("__VISER_EMBED_DATA__")[1][:200]
    assert main(["view", str(rollouts[0]), "--export", str(out)]) == 2
    assert "directory" in capsys.readouterr().err


def test_a_corrupt_rollout_in_a_directory_is_reported_not_fatal(rollouts, tmp_path):
    import zipfile

    good = rollouts[1][1]
    (tmp_path / "a").mkdir()
    broken = tmp_path / "a" / "broken.rollout.npz"
    data = bytearray(good.read_bytes())
    with zipfile.ZipFile(good) as zf:
        info = zf.getinfo("arrays/body_pos.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 20
    data[start : start + 16] = bytes(16)
    broken.write_bytes(bytes(data))
    (tmp_path / "b.rollout.npz").write_bytes(good.read_bytes())
    viewer = ViewerApp(tmp_path, port=0, verbose=False)
    try:
        assert set(viewer.files) == {"a/broken.rollout.npz", "b.rollout.npz"}
        assert "cannot open" in viewer.message.content  # the first (broken) one
        viewer.rollout_menu.value = "b.rollout.npz"
        assert viewer.rollout is not None and viewer.message.content == ""
        viewer.rollout_menu.value = "a/broken.rollout.npz"
        assert "cannot open" in viewer.message.content
        assert viewer.rollout.path.name == "b.rollout.npz"  # the good one stays shown
    finally:
        viewer.close()
