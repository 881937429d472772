"""`mh-mujoco view ROLLOUT --export FILE.html`: one standalone page that plays an episode.

Built with viser's own static export (viser >= 1.1: `ViserServer.get_scene_serializer()` and
`StateSerializer.as_html()`): the scene and one pose update per real step (with the real step's
duration between them) are recorded into a self-contained HTML page (viser's client, inlined,
and the recording as base64). The page plays without a server and has play/pause, a timeline,
speed and looping.
"""

from __future__ import annotations

from pathlib import Path

from mh_mujoco.files import atomic_write_text
from mh_mujoco.record import Rollout
from mh_mujoco.viewer.app import camera_pose, quiet
from mh_mujoco.viewer.scene import RolloutScene


def export_html(rollout: Rollout, out: str | Path, episode: int = 0) -> Path:
    """Write a standalone HTML page playing `episode` of `rollout`; returns its path."""
    import viser

    out = Path(out)
    with quiet(True):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.scene.set_up_direction("+z")
        position, look_at = camera_pose(rollout.bounds)
        server.initial_camera.position = position
        server.initial_camera.look_at = look_at
        scene = RolloutScene(server.scene, rollout, episode)
        serializer = server.get_scene_serializer()
        dt = float(rollout.header["control_dt"])
        for frame in range(rollout.num_frames):
            scene.show(episode, frame)
            serializer.insert_sleep(dt)
        html = serializer.as_html()
    finally:
        with quiet(True):
            server.stop()
    atomic_write_text(out, html)
    return out
