"""A real browser (Debian's headless chromium, WebGL on SwiftShader) shows the robots where the
chosen step puts them.

Chromium is driven through its DevTools protocol (a websocket; `websockets` comes with viser).
The page's camera is the viewer's own (`camera_pose` of the arena, viser's default field of
view), so every recorded world position projects to a known canvas pixel (a pinhole camera).
A check looks in a small window there for robot-blue (or goal-green) pixels, and for none where
the robots stood at another step; the colour classes are disjoint, so a trail is never taken for
a robot. In the same picture each robot's trail must end where the robot is: trail blue on its
path a little behind it, none on its path ahead (where that lies clear of every trail so far). Both the live viser server and the standalone `--export` page are moved along their
timeline from the page and checked after each move; the live one also with its robots hidden.

Without /usr/bin/chromium (tools/ensure_chromium.sh installs it) the tests skip, except under CI
(`CI` set, and not to false or 0), where they fail.
"""

from __future__ import annotations

import base64
import io
import json
import math
import re
import subprocess
import time
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from conftest import in_ci

import mh_mujoco
from mh_mujoco.evaluate import run_episodes
from mh_mujoco.policies import HeuristicPolicy
from mh_mujoco.record import Rollout, RolloutRecorder, read_rollout, write_rollout
from mh_mujoco.viewer.app import camera_pose

CHROMIUM = Path("/usr/bin/chromium")
# Wide enough that the arena lies clear of the live page's control panel (about 340 px, right).
VIEWPORT = (1120, 500)
GIZMO_CORNER = 120  # px: viser's orientation gizmo sits in the canvas's bottom-left corner
LOAD_TIMEOUT = 60.0  # s: first picture of a page (software WebGL on two busy cores: 15 s)
EXPORT_ROBOT_SHARE = 0.25
"""In the exported page a robot's trail ends under it (it is drawn in the same frame, by
design), and some runs on two busy cores showed only 2-5 of a robot's 7-8 robot-blue pixels
at step 30 (others 15): there a quarter of the disc counts as the robot showing. A hidden or
misplaced robot still shows none."""
CHANGE_TIMEOUT = 30.0  # s: the picture after a change (about 1 s here)
# The share of a robot's projected disc that must show robot blue (a robot on its goal shows
# about 0.2: the goal's box tops it) and of a goal's projected square that must show green.
ROBOT_COVER, GOAL_COVER = 0.1, 0.25
TRAIL_Z = 0.02  # m: the trails' height (mh_mujoco.viewer.scene.TRAIL_Z)
TRAIL_CLEAR = 3.0  # robot radii: a trail point checked is this far from robots and other trails
TRAIL_HALF, TRAIL_NEED = 4, 2  # px: a trail window's half side; trail pixels that count


class Browser:
    """One headless chromium with a DevTools websocket to its first page, VIEWPORT CSS pixels
    at one device pixel each (so screenshot pixels are CSS pixels)."""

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
                f"--window-size={VIEWPORT[0]},{VIEWPORT[1]}",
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
        width, height = VIEWPORT
        self.call(
            "Emulation.setDeviceMetricsOverride",
            width=width,
            height=height,
            deviceScaleFactor=1,
            mobile=False,
        )

    def call(self, method: str, **params) -> dict:
        self._id += 1
        self.socket.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.recv(timeout=60))
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]

    def open(self, url: str) -> None:
        self.call("Page.enable")
        self.call("Page.navigate", url=url)

    def evaluate(self, expression: str):
        """The JSON value of a JavaScript expression in the page."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression[:60]}...: {result['exceptionDetails']}")
        return result["result"].get("value")

    def click(self, x: float, y: float) -> None:
        """A left click at CSS pixel (x, y), as a mouse would make it."""
        self.call("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)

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


# The WebGL canvas (viser also keeps a zero-sized one): its CSS rect, or null before it exists.
CANVAS_RECT = """(() => {
  const c = [...document.querySelectorAll('canvas')].find(c => c.width > 0 && c.height > 0);
  if (!c) return null;
  const r = c.getBoundingClientRect();
  return [r.x, r.y, r.width, r.height];
})()"""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera as three.js draws it: vertical field of view, square pixels, and the
    world's +z kept up (viser's `set_up_direction("+z")`)."""

    position: np.ndarray
    look_at: np.ndarray
    fov: float  # rad, vertical

    @classmethod
    def of(cls, rollout: Rollout) -> Camera:
        """The camera both pages start with: the viewer's pose, viser's default field of view."""
        import viser

        position, look_at = camera_pose(rollout.bounds)
        fov = viser.InitialCameraConfig(lambda _message: None).fov  # never set by the viewer
        return cls(np.asarray(position, float), np.asarray(look_at, float), fov)

    def project(self, points: np.ndarray, rect) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) CSS pixels of (N, 3) world points on a canvas at `rect` (x, y, w, h), and the
        (N,) pixels per metre there (a length's size on screen)."""
        forward = self.look_at - self.position
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, (0.0, 0.0, 1.0))
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        d = np.asarray(points, float) - self.position
        depth = d @ forward
        x, y, w, h = rect
        focal = (h / 2) / math.tan(self.fov / 2)
        u = x + w / 2 + focal * (d @ right) / depth
        v = y + h / 2 - focal * (d @ up) / depth
        return np.column_stack((u, v)), focal / depth


def _channels(image: np.ndarray):
    return (image[..., i].astype(int) for i in range(3))


def robot_blue(image: np.ndarray) -> np.ndarray:
    """(H, W) mask of a lit robot's blue (ROBOT_RGBA under viser's lights: about (50..145,
    95..170, 215..240)). A trail (TRAIL_RGBA, unlit: (0, 53, 196), anti-aliased towards the
    background) has less blue for its red, the GUI's accents are not on the canvas windows
    checked, and the spawn region's light blue has b < 205."""
    r, g, b = _channels(image)
    return (b >= 205 + 0.2 * r) & (b - r >= 90) & (b - g >= 60)


def trail_blue(image: np.ndarray) -> np.ndarray:
    """(H, W) mask of a trail's saturated blue (also under the goal region's translucent green,
    about (40, 90, 185)); never robot blue, nor the spawn region's pale blue (b - r < 70)."""
    r, g, b = _channels(image)
    return (b >= 150) & (b - r >= 100) & (b - g >= 70) & ~robot_blue(image)


def goal_green(image: np.ndarray) -> np.ndarray:
    """(H, W) mask of a goal's green (GOAL_RGBA, lit), not the goal region's pale green."""
    r, g, b = _channels(image)
    return (g >= r + 50) & (g >= b + 50)


@dataclass(frozen=True)
class Window:
    """A square of canvas pixels around one projected point, and what must show there."""

    label: str
    centre: tuple[int, int]  # (u, v) px
    half: int  # px
    need: int  # pixels of the colour that count as "there"

    def count(self, mask: np.ndarray) -> int:
        u, v = self.centre
        return int(mask[v - self.half : v + self.half + 1, u - self.half : u + self.half + 1].sum())

    def overlaps(self, other: Window) -> bool:
        reach = self.half + other.half
        return all(abs(a - b) <= reach for a, b in zip(self.centre, other.centre, strict=True))


class View:
    """Where a page's robots and goals must show: the rollout's positions through the camera."""

    def __init__(self, rollout: Rollout, episode: int = 0):
        self.rollout, self.episode = rollout, episode
        self.camera = Camera.of(rollout)
        header = rollout.header
        self.radius = float(header["robot_radius"])
        self.robot_bodies = [int(b) for b in header["robot_bodies"]]
        self.goal_bodies = [int(b) for b in header["goal_bodies"]]
        self.goal_half = float(rollout.load_model().geom("goal0").size[0])

    def robots(self, frame: int, rect) -> list[Window]:
        """A window per robot at its recorded position at `frame`."""
        points = self.rollout.arrays["body_pos"][self.episode, frame, self.robot_bodies]
        pixels, scale = self.camera.project(points, rect)
        windows = []
        for i, ((u, v), s) in enumerate(zip(pixels, scale, strict=True)):
            radius = s * self.radius
            need = math.ceil(ROBOT_COVER * math.pi * radius**2)
            windows.append(
                Window(f"robot{i}@{frame}", (round(u), round(v)), math.ceil(radius), need)
            )
        return windows

    def trails(self, frame: int, rect) -> tuple[list[Window], list[Window]]:
        """Windows where the trails must show at `frame`, and where they must not.

        For each robot: the latest point of its path behind it that lies TRAIL_CLEAR radii from
        every robot (the trail runs through it), and the first point of its path ahead that
        lies TRAIL_CLEAR radii from every robot and from every robot's path so far (a trail
        that ran ahead of its robot would show there). Either may be missing: a robot that has
        not moved far, or one that stays put.
        """
        xy = self.rollout.arrays["robot_xy"][self.episode]  # (F, N, 2)
        clear = TRAIL_CLEAR * self.radius
        starts, ends = xy[:frame].reshape(-1, 2), xy[1 : frame + 1].reshape(-1, 2)

        def free_of_robots(point) -> bool:
            return bool(np.min(np.linalg.norm(xy[frame] - point, axis=-1)) >= clear)

        def free_of_trails(point) -> bool:
            if not len(starts):
                return True
            edge = ends - starts
            t = np.clip(np.einsum("ij,ij->i", point - starts, edge) / np.maximum(
                np.einsum("ij,ij->i", edge, edge), 1e-12), 0, 1)  # fmt: skip
            return bool(
                np.min(np.linalg.norm(starts + t[:, None] * edge - point, axis=-1)) >= clear
            )

        behind, ahead = [], []
        for i in range(xy.shape[1]):
            back = [j for j in range(frame) if free_of_robots(xy[j, i])]
            forth = [
                j
                for j in range(frame + 1, len(xy))
                if free_of_robots(xy[j, i]) and free_of_trails(xy[j, i])
            ]
            for label, steps, out in (("behind", back[-1:], behind), ("ahead", forth[:1], ahead)):
                for j in steps:
                    pixels, _ = self.camera.project(np.array([[*xy[j, i], TRAIL_Z]]), rect)
                    centre = (round(pixels[0, 0]), round(pixels[0, 1]))
                    out.append(
                        Window(f"trail{i}@{frame} {label} ({j})", centre, TRAIL_HALF, TRAIL_NEED)
                    )
        return behind, ahead

    def goals(self, rect) -> list[Window]:
        """A window per goal at its recorded position (frame 0: goals stay put in an episode)."""
        points = self.rollout.arrays["body_pos"][self.episode, 0, self.goal_bodies]
        pixels, scale = self.camera.project(points, rect)
        windows = []
        for j, ((u, v), s) in enumerate(zip(pixels, scale, strict=True)):
            half = s * self.goal_half
            need = math.ceil(GOAL_COVER * (2 * half) ** 2)
            windows.append(Window(f"goal{j}", (round(u), round(v)), math.ceil(half) + 1, need))
        return windows


def assert_clear(browser: Browser, rect, windows: list[Window]) -> None:
    """Each window lies on the canvas, uncovered by the page (GUI panels, notifications) and
    outside the orientation gizmo's corner; otherwise the checks would look at the wrong
    pixels (a set-up error of the test, not a finding)."""
    x, y, w, h = rect
    for win in windows:
        u, v = win.centre
        assert x + win.half <= u < x + w - win.half and y + win.half <= v < y + h - win.half, (
            f"{win.label} projects to ({u}, {v}), off the canvas {rect}"
        )
        in_gizmo = u - win.half < x + GIZMO_CORNER and v + win.half > y + h - GIZMO_CORNER
        assert not in_gizmo, f"{win.label} at ({u}, {v}) is in the gizmo's corner"
        tag = browser.evaluate(f"document.elementFromPoint({u}, {v})?.tagName")
        assert tag == "CANVAS", f"{win.label} at ({u}, {v}) is covered by a page element ({tag})"


def scene_problems(
    image: np.ndarray,
    view: View,
    rect,
    frame: int,
    away: int | None = None,
    goals: bool = False,
    robots: bool = True,
    robot_share: float = 1.0,
) -> list[str]:
    """How `image` differs from the scene at `frame` (empty when it matches).

    Args:
        image: a screenshot.
        view: the page's rollout and camera.
        rect: the canvas's CSS rect (x, y, w, h).
        frame: the step that must be shown.
        away: a step whose robot positions must show no robot (their trails may pass there).
        goals: also check that every goal shows.
        robots: False: no robot may show at `frame`'s positions (the robots layer is hidden),
            but the trails must end there.
        robot_share: the share of a robot window's `need` that counts as the robot showing.
    """
    blue, problems = robot_blue(image), []
    for win in view.robots(frame, rect):
        found, need = win.count(blue), math.ceil(robot_share * win.need)
        if robots and found < need:
            problems.append(f"{win.label}: {found} robot-blue px at {win.centre}, want >= {need}")
        if not robots and found >= win.need:
            problems.append(f"{win.label}: {found} robot-blue px at {win.centre} (robots hidden)")
        if not robots and win.count(trail_blue(image)) == 0:
            problems.append(f"{win.label}: no trail ends at {win.centre}")
    for win in view.robots(away, rect) if away is not None else []:
        if (found := win.count(blue)) >= win.need:
            problems.append(f"{win.label}: {found} robot-blue px at {win.centre}; shown at {frame}")
    green = goal_green(image)
    for win in view.goals(rect) if goals else []:
        if (found := win.count(green)) < win.need:
            problems.append(
                f"{win.label}: {found} goal-green px at {win.centre}, want >= {win.need}"
            )
    return problems


def trail_problems(image: np.ndarray, view: View, rect, frame: int) -> list[str]:
    """How the trails in `image` fail to end at the robots' positions at `frame` (empty when
    they do): trail blue at each `View.trails` point behind a robot, none at those ahead."""
    trail, problems = trail_blue(image), []
    behind, ahead = view.trails(frame, rect)
    for win in behind:
        if (found := win.count(trail)) < win.need:
            problems.append(f"{win.label}: {found} trail px at {win.centre}, want >= {win.need}")
    for win in ahead:
        if (found := win.count(trail)) > 0:
            problems.append(f"{win.label}: {found} trail px at {win.centre}, past the robot")
    return problems


class FrameGate:
    """Holds a page's animation frames back and runs them one at a time (`step`).

    Installed, the page draws only when stepped, so each picture is the page one frame after
    the last: a change the page makes a frame (or more) after another (viser's client applies
    poses in the frame they arrive in, other updates after a React re-render) is caught in the
    picture between them, however fast or slow the machine.
    """

    INSTALL = """(() => {
      if (window.__frameGate) return;
      const queue = [];
      window.__frameGate = queue;
      window.requestAnimationFrame = callback => queue.push(callback);
      window.cancelAnimationFrame = () => {};
    })()"""
    STEP = """(() => {
      const due = window.__frameGate.splice(0);
      const now = performance.now();
      due.forEach(callback => callback(now));
      return due.length;
    })()"""

    def __init__(self, browser: Browser):
        self.browser = browser
        browser.evaluate(self.INSTALL)
        time.sleep(0.5)  # frames already asked for run (or queue up) before the change to see
        self.step()

    def step(self) -> None:
        """Run the animation frames the page has asked for since the last step."""
        self.browser.evaluate(self.STEP)


def wait_for(
    browser: Browser,
    problems_of: Callable[[np.ndarray], list[str]],
    timeout: float,
    gate: FrameGate | None = None,
) -> tuple[np.ndarray, list[str]]:
    """Screenshot until `problems_of` finds none or `timeout` s pass; the last image and its
    problems (with a `gate`, one animation frame runs before each picture). Only how long a
    failure takes depends on the timeout, never the verdict."""
    deadline = time.time() + timeout
    while True:
        if gate is not None:
            gate.step()
        image = browser.screenshot()
        problems = problems_of(image)
        if not problems or time.time() > deadline:
            return image, problems
        time.sleep(0.5)


def wait_for_canvas(browser: Browser, timeout: float = LOAD_TIMEOUT) -> list[float]:
    """The canvas's rect once the page has laid it out (before, it is 300 x 150 px)."""
    deadline = time.time() + timeout
    while (rect := browser.evaluate(CANVAS_RECT)) is None or rect[2] != VIEWPORT[0]:
        assert time.time() < deadline, f"the page never laid out its WebGL canvas ({rect})"
        time.sleep(0.5)
    return rect


def expect_scene(
    browser, view, rect, tmp_path, name, timeout=CHANGE_TIMEOUT, gate=None, **what
) -> None:
    """Wait for the scene `what` describes (see `scene_problems`); fail with what is wrong.

    The trails are judged in the first picture that shows the robots as `what` says, without
    waiting for them: robots and trails must change together, in the same picture (with a
    FrameGate, the same animation frame)."""
    import imageio.v3 as iio

    robots = view.robots(what["frame"], rect)
    goals = view.goals(rect) if what.get("goals") else []
    away = view.robots(what["away"], rect) if what.get("away") is not None else []
    behind, ahead = view.trails(what["frame"], rect)
    assert_clear(browser, rect, robots + goals + away + behind + ahead)
    for a in away:  # a robot must move out of its own window to tell the steps apart
        assert not any(a.overlaps(r) for r in robots), f"{name}: {a.label} overlaps the shown step"
    image, problems = wait_for(
        browser, lambda im: scene_problems(im, view, rect, **what), timeout, gate
    )
    iio.imwrite(tmp_path / f"{name}.png", image)  # kept for inspection
    if not problems:
        problems = trail_problems(image, view, rect, what["frame"])
    assert not problems, f"{name} ({tmp_path / name}.png, canvas {rect}): " + "; ".join(problems)


# The CSS rect of a slider's track: the live GUI's slider labelled `label`, or (label null) the
# exported page's timeline, its only slider.
SLIDER_TRACK = """(label => {
  let root = document;
  if (label !== null) {
    const l = [...document.querySelectorAll('label')].find(e => e.textContent === label);
    root = l && document.getElementById(l.htmlFor);
  }
  const t = root && root.querySelector('.mantine-Slider-trackContainer');
  if (!t) return null;
  const r = t.getBoundingClientRect();
  return [r.x, r.y, r.width, r.height];
})(%s)"""


# The value the live GUI's slider labelled `label` shows (its thumb's aria-valuenow).
SLIDER_VALUE = """(label => {
  const l = [...document.querySelectorAll('label')].find(e => e.textContent === label);
  return document.getElementById(l.htmlFor).querySelector('[role=slider]').ariaValueNow;
})(%s)"""

# The exported page's playback: paused (its button offers "play"), and the time it shows.
PAUSED = "!!document.querySelector('.tabler-icon-player-play-filled')"
TIME_SHOWN = "document.querySelector('.mantine-NumberInput-input').value"


def click_slider(browser: Browser, fraction: float, label: str | None = None) -> None:
    """Click a slider's track at `fraction` of its length (where a user would)."""
    x, y, w, h = browser.evaluate(SLIDER_TRACK % json.dumps(label))
    browser.click(x + fraction * w, y + h / 2)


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
    if not CHROMIUM.exists():
        message = f"{CHROMIUM} is absent (run tools/ensure_chromium.sh)"
        if in_ci():
            pytest.fail(f"{message}; under CI a missing browser fails", pytrace=False)
        pytest.skip(message)
    instance = Browser(tmp_path / "profile")
    yield instance
    instance.close()


def test_live_viewer_shows_the_step_chosen_on_its_slider(rollout_path, browser, tmp_path):
    from mh_mujoco.viewer.app import ViewerApp

    view = View(read_rollout(rollout_path))
    last = view.rollout.num_frames - 1
    step = last // 2
    app = ViewerApp(rollout_path, port=0, verbose=False)
    try:
        browser.open(f"http://127.0.0.1:{app.port}/")
        rect = wait_for_canvas(browser)
        expect_scene(
            browser, view, rect, tmp_path, "live-0", LOAD_TIMEOUT, frame=0, away=step, goals=True
        )
        camera = next(iter(app.server.get_clients().values())).camera
        assert np.allclose(camera.position, view.camera.position, atol=1e-6), camera.position
        assert np.allclose(camera.look_at, view.camera.look_at, atol=1e-6), camera.look_at
        assert camera.fov == pytest.approx(view.camera.fov), camera.fov

        gate = FrameGate(browser)
        click_slider(browser, step / last, label="step")
        expect_scene(browser, view, rect, tmp_path, f"live-{step}", gate=gate, frame=step, away=0)
        assert int(app.step_slider.value) == step
        assert browser.evaluate(SLIDER_VALUE % json.dumps("step")) == str(step)
        shown = browser.evaluate("document.body.innerText")
        assert f"step {step} / {last}" in shown, "the panel does not name the step shown"

        app.layer_boxes["robots"].value = False
        expect_scene(
            browser, view, rect, tmp_path, "live-hidden", gate=gate, frame=step, robots=False
        )
    finally:
        app.close()


def test_exported_page_shows_the_step_chosen_on_its_timeline(rollout_path, browser, tmp_path):
    from mh_mujoco.viewer.export import export_html

    view = View(read_rollout(rollout_path))
    dt = float(view.rollout.header["control_dt"])
    duration = view.rollout.num_frames * dt  # frame k shows from k dt to (k + 1) dt
    page = export_html(view.rollout, tmp_path / "page.html")
    browser.open(page.resolve().as_uri())
    deadline = time.time() + LOAD_TIMEOUT
    while browser.evaluate(SLIDER_TRACK % "null") is None:  # the recording is still loading
        assert time.time() < deadline, "the exported page never showed its timeline"
        time.sleep(0.5)
    rect = wait_for_canvas(browser)  # above the timeline's bar
    early, late = view.rollout.num_frames // 4, 3 * view.rollout.num_frames // 4
    behind, ahead = view.trails(early, rect)  # mid-route: every trail is checked both ways
    assert len(behind) == len(ahead) == len(view.robot_bodies), (behind, ahead)
    for frame, away, timeout in ((late, early, LOAD_TIMEOUT), (early, late, CHANGE_TIMEOUT)):
        target = (frame + 0.5) * dt
        # The first click pauses the playback (while it plays, a slow frame can move it on
        # past the click); the second sets the time.
        for _ in range(2):
            click_slider(browser, target / duration)
        assert browser.evaluate(PAUSED), "a click on the timeline did not pause the playback"
        shown = float(browser.evaluate(TIME_SHOWN))
        assert abs(shown - target) <= 0.05 + 1e-6, f"the timeline shows {shown} s, not {target} s"
        expect_scene(
            browser,
            view,
            rect,
            tmp_path,
            f"export-{frame}",
            timeout,
            frame=frame,
            away=away,
            goals=frame == early,
            robot_share=EXPORT_ROBOT_SHARE,
        )
    # on again, a frame at a time: the first frame that shows the robots at `late` shows the
    # trails ending at them (a step forward keeps every node; a step back hides and re-adds them)
    gate = FrameGate(browser)
    click_slider(browser, (late + 0.5) * dt / duration)
    expect_scene(
        browser,
        view,
        rect,
        tmp_path,
        f"export-{late}-gated",
        gate=gate,
        frame=late,
        away=early,
        robot_share=EXPORT_ROBOT_SHARE,
    )
