"""`mh-mujoco view PATH`: a viser web viewer of rollout files.

PATH is one rollout file or a directory; a directory's rollouts (found under it, resolved, no
symlink escaping it) fill a dropdown. The GUI has an episode selector, a timeline slider,
play/pause, speed and loop, a toggle per layer, and a panel with the step's rewards, coverage
and success. Only the rollout files found at start-up are ever opened; the HTTP server serves
viser's client and nothing else.
"""

from __future__ import annotations

import contextlib
import io
import sys
import threading
import time
from pathlib import Path
from typing import Any

from mh_mujoco.errors import UserError
from mh_mujoco.record import Rollout, RolloutError, read_rollout
from mh_mujoco.record_checks import DEFAULT_MAX_MIB
from mh_mujoco.viewer.browse import find_rollouts, inside
from mh_mujoco.viewer.scene import RolloutScene, layer_names

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


@contextlib.contextmanager
def quiet(enabled: bool):
    """Silence viser's start-up banner and stop notice (printed to stdout by rich)."""
    if not enabled:
        yield
        return
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _panel_markdown(rollout: Rollout, episode: int, frame: int) -> str:
    stats = rollout.frame_stats(episode, frame)
    lines = [
        f"**{rollout.header['task']}** · {rollout.header['policy']} · seed {rollout.header['seed']}",
        "",
        f"episode {episode} · step {frame} / {rollout.num_frames - 1}",
        "",
        "| figure | value |",
        "|---|---|",
    ]
    for key, value in stats.items():
        lines.append(
            f"| {key} | {value:.3f} |"
            if key != "success"
            else f"| success | {'yes' if value else 'no'} |"
        )
    return "\n".join(lines)


def camera_pose(bounds) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(position, look_at) of an oblique camera that sees the whole arena."""
    (xmin, ymin), (xmax, ymax) = bounds
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    span = max(xmax - xmin, ymax - ymin)
    return (cx, cy - 0.9 * span, 1.1 * span), (cx, cy, 0.0)


class ViewerApp:
    """A viser server browsing the rollouts under `path` (see the module docstring).

    Args:
        path: a rollout file or a directory.
        host: the address to bind (127.0.0.1: this machine only).
        port: the port (0: any free port; see `port` after start).
        verbose: let viser log its URL.
    """

    def __init__(
        self,
        path: str | Path,
        host: str = "127.0.0.1",
        port: int = 8080,
        verbose: bool = True,
        max_rollout_mib: float = DEFAULT_MAX_MIB,
    ):
        import viser

        self.max_rollout_mib = max_rollout_mib
        root = Path(path)
        if not root.exists():
            raise UserError(f"{path}: no such rollout file or directory")
        root = root.resolve()
        self.root = root if root.is_dir() else root.parent
        files = [root] if root.is_file() else find_rollouts(root)
        if not files:
            raise UserError(
                f"{path}: no rollout files (*.npz written by `mh-mujoco rollout`) under it"
            )
        self.files = {str(f.relative_to(self.root)): f for f in files}
        if root.is_file():
            # a bad single file is refused before a server starts
            read_rollout(root, max_mib=max_rollout_mib).load_model()
        try:
            with quiet(not verbose):
                self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
        except OSError as exc:
            raise UserError(
                f"cannot serve on {host}:{port} ({exc.strerror or exc}); pick another --port"
            ) from exc
        self.server.scene.set_up_direction("+z")
        self.lock = threading.RLock()
        self.rollout_scene: RolloutScene | None = None
        self.rollout: Rollout | None = None
        self._stop = threading.Event()
        self._build_gui()
        self.load(next(iter(self.files)))
        self._player = threading.Thread(
            target=self._play_loop, name="mh-mujoco-player", daemon=True
        )
        self._player.start()

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return self.server.get_port()

    def _build_gui(self) -> None:
        gui = self.server.gui
        self.rollout_menu = gui.add_dropdown(
            "rollout", tuple(self.files), initial_value=next(iter(self.files))
        )
        self.episode_slider = gui.add_slider("episode", min=0, max=1, step=1, initial_value=0)
        self.step_slider = gui.add_slider("step", min=0, max=1, step=1, initial_value=0)
        self.play = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
        self.loop = gui.add_checkbox("loop", initial_value=True)
        self.layer_folder = gui.add_folder("layers")
        self.layer_boxes: dict[str, Any] = {}
        self.panel = gui.add_markdown("")
        self.message = gui.add_markdown("")

        @self.rollout_menu.on_update
        def _(_event) -> None:
            self.load(self.rollout_menu.value)

        @self.episode_slider.on_update
        def _(_event) -> None:
            self.show(int(self.episode_slider.value), int(self.step_slider.value))

        @self.step_slider.on_update
        def _(_event) -> None:
            self.show(int(self.episode_slider.value), int(self.step_slider.value))

    def load(self, name: str) -> None:
        """Open rollout `name` (a key of `files`, relative to the root) and show its frame 0."""
        path = self.files.get(name) if isinstance(name, str) else None
        if path is None:  # only files found at start-up are ever read
            self.message.content = f"unknown rollout {name!r}"
            return
        if inside(self.root, path) != path:  # since replaced by a link leading elsewhere
            self.message.content = (
                f"**cannot open** {name}: it is gone or no longer resolves inside {self.root}"
            )
            return
        try:
            rollout = read_rollout(path, max_mib=self.max_rollout_mib)
            rollout.load_model()  # a scene that does not compile is refused here, not mid-build
        except RolloutError as exc:
            self.message.content = f"**cannot open** {name}: {exc}"
            return
        with self.lock, self.server.atomic():
            if self.rollout_scene is not None:
                self.rollout_scene.remove()
            self.rollout = rollout
            self.rollout_scene = RolloutScene(self.server.scene, rollout)
            self._rebuild_layer_toggles(layer_names(rollout))
            position, look_at = camera_pose(rollout.bounds)
            self.server.initial_camera.position = position
            self.server.initial_camera.look_at = look_at
            for client in self.server.get_clients().values():
                client.camera.position, client.camera.look_at = position, look_at
            self.message.content = ""
            self.episode_slider.max = max(1, rollout.num_episodes - 1)
            self.episode_slider.disabled = rollout.num_episodes == 1
            self.step_slider.max = rollout.num_frames - 1
            self.episode_slider.value = 0  # type: ignore[misc]
            self.step_slider.value = 0  # type: ignore[misc]
            self.show(0, 0)

    def _rebuild_layer_toggles(self, names: list[str]) -> None:
        for box in self.layer_boxes.values():
            box.remove()
        self.layer_boxes = {}
        with self.layer_folder:
            for name in names:
                box = self.server.gui.add_checkbox(name, initial_value=True)

                def toggle(_event, name=name, box=box) -> None:
                    if self.rollout_scene is not None:
                        self.rollout_scene.set_visible(name, bool(box.value))

                box.on_update(toggle)
                self.layer_boxes[name] = box

    def show(self, episode: int, frame: int) -> None:
        """Pose the scene at `frame` of `episode` and update the panel."""
        with self.lock:
            if self.rollout_scene is None or self.rollout is None:
                return
            episode = min(max(episode, 0), self.rollout.num_episodes - 1)
            frame = min(max(frame, 0), self.rollout.num_frames - 1)
            with self.server.atomic():
                self.rollout_scene.show(episode, frame)
            self.panel.content = _panel_markdown(self.rollout, episode, frame)

    def step_forward(self) -> None:
        """Advance the timeline by one step (wrapping when `loop` is on, else stopping)."""
        with self.lock:
            if self.rollout is None:
                return
            nxt = int(self.step_slider.value) + 1
            if nxt >= self.rollout.num_frames:
                if not self.loop.value:
                    self.play.value = False  # type: ignore[misc]
                    return
                nxt = 0
            self.step_slider.value = nxt  # type: ignore[misc]

    def _play_loop(self) -> None:
        while not self._stop.is_set():
            dt = 0.1 if self.rollout is None else float(self.rollout.header["control_dt"])
            speed = float(self.speed.value.rstrip("x"))
            if self._stop.wait(dt / speed):
                return
            if self.play.value:
                self.step_forward()

    def close(self) -> None:
        """Stop playback and the server."""
        self._stop.set()
        self._player.join(timeout=2)
        with quiet(True):
            self.server.stop()


def exposure_warning(host: str) -> str | None:
    """A warning line when `host` is reachable from other machines (not a loopback address)."""
    import ipaddress

    if host == "localhost":
        return None
    try:
        if ipaddress.ip_address(host).is_loopback:
            return None
    except ValueError:  # a host name
        pass
    return (
        f"warning: serving on {host}: anyone who can reach this machine can view these "
        "rollouts (the default, 127.0.0.1, serves this machine only)"
    )


def serve(
    path: str | Path,
    host: str = "127.0.0.1",
    port: int = 8080,
    max_rollout_mib: float = DEFAULT_MAX_MIB,
) -> None:
    """Run the viewer until Ctrl-C."""
    app = ViewerApp(path, host=host, port=port, verbose=False, max_rollout_mib=max_rollout_mib)
    warning = exposure_warning(host)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    shown = "localhost" if host in ("127.0.0.1", "localhost") else host
    print(
        f"viewing {len(app.files)} rollout(s) from {app.root} at http://{shown}:{app.port} "
        "(Ctrl-C to stop)",
        flush=True,
    )
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        app.close()
