"""A real browser (Debian's headless chromium, WebGL on SwiftShader) shows the viewer's scene.

Chromium is driven through its DevTools protocol (a websocket; `websockets` comes with viser):
load the page, wait until the canvas shows robot-blue pixels (or a deadline), screenshot.
Both the live viser server and the standalone `--export` page are checked. The test skips only
when /usr/bin/chromium is absent (install it with tools/ensure_chromium.sh).
"""

from __future__ import annotations

import base64
import io
import json
import re
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.evaluate import run_episodes
from mh_mujoco.policies import HeuristicPolicy
from mh_mujoco.record import RolloutRecorder, read_rollout, write_rollout

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="/usr/bin/chromium is absent (run tools/ensure_chromium.sh)"
)
SIZE = (900, 640)


class Browser:
    """One headless chromium with a DevTools websocket to its first page."""

    def __init__(self, profile: Path):
        from websockets.sync.client import connect

        self.process = subprocess.Popen(
            [
                str(CHROMIUM),
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--use-gl=swiftshader",
                "--enable-unsafe-swiftshader",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                f"--window-size={SIZE[0]},{SIZE[1]}",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        port, deadline = None, time.time() + 30
        while port is None and time.time() < deadline:
            line = self.process.stderr.readline()
            if not line and self.process.poll() is not None:
                break
            match = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            port = int(match.group(1)) if match else None
        if port is None:
            self.close()
            raise RuntimeError("chromium did not start its DevTools endpoint")
        pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10))
        page = next(p for p in pages if p["type"] == "page")
        self.socket = connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=10)
        self._id = 0

    def call(self, method: str, **params) -> dict:
        self._id += 1
        self.socket.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.recv(timeout=60))
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]

    def screenshot(self) -> np.ndarray:
        import imageio.v3 as iio

        data = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return iio.imread(io.BytesIO(data))[..., :3]

    def close(self) -> None:
        if getattr(self, "socket", None) is not None:
            self.socket.close()
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()


def robot_blue(image: np.ndarray) -> np.ndarray:
    """(H, W) mask of robot-blue pixels: ROBOT_RGBA (0.15, 0.35, 0.85) under any lighting, not
    the GUI's lighter button blue (about (34, 139, 230): more green)."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (b > 90) & (r < 0.35 * b) & (g < 0.5 * b)


def non_background(image: np.ndarray) -> float:
    """Fraction of pixels that differ from the page's median colour."""
    background = np.median(image.reshape(-1, 3), axis=0)
    return float((np.abs(image.astype(int) - background).sum(-1) > 40).mean())


def shows_the_scene(image: np.ndarray) -> bool:
    """The arena is drawn (not a blank page) and robots show in robot blue."""
    return non_background(image) > 0.05 and robot_blue(image).sum() >= 20


def wait_for_scene(browser: Browser, url: str, timeout: float = 45.0) -> np.ndarray:
    """Load `url`, then screenshot until the scene shows (software WebGL: ~15 s here)."""
    browser.call("Page.enable")
    browser.call("Page.navigate", url=url)
    deadline = time.time() + timeout
    while True:
        time.sleep(1.0)
        image = browser.screenshot()
        if shows_the_scene(image) or time.time() > deadline:
            return image


@pytest.fixture(scope="module")
def rollout_path(tmp_path_factory):
    env = mh_mujoco.make_env("spread_low", num_envs=1, seed=0, flat=True)
    recorder = RolloutRecorder(env, 1)
    run_episodes(env, recorder.wrap(HeuristicPolicy(env)), 1, 0, on_step=recorder.on_step)
    return write_rollout(
        tmp_path_factory.mktemp("browser") / "b.rollout.npz",
        recorder.rollout(policy="heuristic", seed=0),
    )


@pytest.fixture()
def browser(tmp_path):
    instance = Browser(tmp_path / "profile")
    yield instance
    instance.close()


def _assert_shows_the_scene(image: np.ndarray, tmp_path: Path, name: str) -> None:
    import imageio.v3 as iio

    iio.imwrite(tmp_path / f"{name}.png", image)  # kept for inspection on failure
    differs = non_background(image)
    assert differs > 0.05, f"{name}: the page is nearly blank ({differs:.3f} non-background)"
    assert robot_blue(image).sum() >= 20, f"{name}: no robot-blue pixels in the screenshot"


def test_live_viewer_renders_in_chromium(rollout_path, browser, tmp_path):
    from mh_mujoco.viewer.app import ViewerApp

    app = ViewerApp(rollout_path, port=0, verbose=False)
    try:
        app.step_slider.value = 20
        image = wait_for_scene(browser, f"http://127.0.0.1:{app.port}/")
    finally:
        app.close()
    _assert_shows_the_scene(image, tmp_path, "live")


def test_exported_page_renders_in_chromium(rollout_path, browser, tmp_path):
    from mh_mujoco.viewer.export import export_html

    page = export_html(read_rollout(rollout_path), tmp_path / "page.html")
    image = wait_for_scene(browser, page.resolve().as_uri())
    _assert_shows_the_scene(image, tmp_path, "export")
