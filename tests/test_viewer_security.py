"""The viewer's exposure: it binds 127.0.0.1 unless told otherwise, never reads or serves a
path outside its root (`..` in names, symlinks to files and directories outside, links swapped
in after start-up), and survives clients that connect and drop in every way a socket can."""

from __future__ import annotations

import base64
import contextlib
import http.client
import os
import socket
import struct
import threading
import time

import numpy as np
import pytest

import mh_mujoco
from mh_mujoco.evaluate import run_episodes
from mh_mujoco.policies import RandomPolicy
from mh_mujoco.record import RolloutRecorder, write_rollout
from mh_mujoco.viewer.app import ViewerApp
from mh_mujoco.viewer.browse import find_rollouts

DEADLINE_S = 60


@pytest.fixture(scope="module")
def rollout_bytes(tmp_path_factory) -> bytes:
    env = mh_mujoco.make_env("spread_low", num_envs=1, seed=2, flat=True)
    recorder = RolloutRecorder(env, 1)
    policy = recorder.wrap(RandomPolicy(np.random.default_rng(2)))
    run_episodes(env, policy, 1, 2, on_step=recorder.on_step)
    path = tmp_path_factory.mktemp("one") / "r.rollout.npz"
    write_rollout(path, recorder.rollout(policy="random", seed=2))
    return path.read_bytes()


@pytest.fixture()
def tree(tmp_path, rollout_bytes):
    """root/ with rollouts and links of every kind; outside/ with rollouts it must not reach."""
    root, outside = tmp_path / "root", tmp_path / "outside"
    (root / "inner").mkdir(parents=True)
    (outside / "deep").mkdir(parents=True)
    for path in (
        root / "inner" / "good.rollout.npz",
        root / "a..b.rollout.npz",  # dots in a name are fine
        outside / "secret.rollout.npz",
        outside / "deep" / "deeper.rollout.npz",
    ):
        path.write_bytes(rollout_bytes)
    (root / "to_secret.rollout.npz").symlink_to(outside / "secret.rollout.npz")
    (root / "rel_secret.rollout.npz").symlink_to(
        os.path.join("..", "outside", "secret.rollout.npz")
    )
    (root / "to_outside_dir").symlink_to(outside, target_is_directory=True)
    (root / "to_outside_dir.rollout.npz").symlink_to(outside, target_is_directory=True)
    (root / "inner" / "up").symlink_to("..", target_is_directory=True)  # a loop
    (root / "self.rollout.npz").symlink_to("self.rollout.npz")  # a link to itself
    (root / "dangling.rollout.npz").symlink_to(tmp_path / "nowhere.rollout.npz")
    (root / "alias.rollout.npz").symlink_to(root / "inner" / "good.rollout.npz")
    return root, outside


def test_browser_never_lists_a_file_outside_its_root(tree):
    root, outside = tree
    found = find_rollouts(root)
    assert found == sorted([root / "a..b.rollout.npz", root / "inner" / "good.rollout.npz"])
    assert all(p.resolve().is_relative_to(root.resolve()) for p in found)
    # a root given through `..` is resolved first
    assert find_rollouts(root / "inner" / "..") == found


def test_viewer_reads_nothing_outside_its_root(tree, monkeypatch):
    root, outside = tree
    import mh_mujoco.viewer.app as app_module

    read = []
    real_read = app_module.read_rollout
    monkeypatch.setattr(
        app_module, "read_rollout", lambda p, **kw: read.append(p) or real_read(p, **kw)
    )
    app = ViewerApp(root, port=0, verbose=False)
    try:
        assert set(app.files) == {"a..b.rollout.npz", "inner/good.rollout.npz"}
        for name in (
            "../outside/secret.rollout.npz",
            "inner/../../outside/secret.rollout.npz",
            "to_secret.rollout.npz",
            "to_outside_dir/secret.rollout.npz",
            str(outside / "secret.rollout.npz"),
            "inner/up/up/a..b.rollout.npz",
            "",
            "\x00",
        ):
            app.rollout_menu.value = name
            assert "unknown rollout" in app.message.content, name
        # a file swapped for a link to the outside after start-up is not opened
        good = root / "inner" / "good.rollout.npz"
        good.unlink()
        good.symlink_to(outside / "secret.rollout.npz")
        app.rollout_menu.value = "inner/good.rollout.npz"
        assert "no longer resolves inside" in app.message.content
        (root / "a..b.rollout.npz").rename(root / "moved")  # and one that is gone
        app.rollout_menu.value = "a..b.rollout.npz"
        assert "is gone" in app.message.content
        assert all(p.resolve().is_relative_to(root.resolve()) for p in read), read
        assert app.rollout.path.name == "a..b.rollout.npz"
    finally:
        app.close()


def test_binds_127_0_0_1_by_default(tree):
    from mh_mujoco.cli import build_parser

    assert build_parser().parse_args(["view", "x"]).host == "127.0.0.1"
    app = ViewerApp(tree[0], port=0, verbose=False)
    try:
        assert app.server.get_host() == "127.0.0.1"
        assert _listening_addresses(app.port) == {"127.0.0.1"}
    finally:
        app.close()


def test_a_non_loopback_host_is_warned_about():
    from mh_mujoco.viewer.app import exposure_warning

    for host in ("127.0.0.1", "127.0.0.2", "localhost", "::1"):
        assert exposure_warning(host) is None, host
    for host in ("0.0.0.0", "::", "192.168.1.5", "myhost.example"):
        assert "anyone who can reach this machine" in exposure_warning(host), host


def _listening_addresses(port: int) -> set[str]:
    """The local addresses of the sockets listening on `port` (from /proc/net/tcp, tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as handle:
            for line in handle.readlines()[1:]:
                fields = line.split()
                address, hex_port = fields[1].rsplit(":", 1)
                if int(hex_port, 16) != port or fields[3] != "0A":  # 0A: LISTEN
                    continue
                raw = bytes.fromhex(address)
                if len(raw) == 4:
                    found.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
                else:
                    words = struct.unpack("<4I", raw)
                    found.add(socket.inet_ntop(socket.AF_INET6, struct.pack(">4I", *words)))
    return found


# -- the HTTP side ---------------------------------------------------------------------------
def _get(port: int, path: str) -> tuple[int, bytes]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=DEADLINE_S)
    try:
        connection.putrequest("GET", path, skip_accept_encoding=True)
        connection.endheaders()
        response = connection.getresponse()
        return response.status, response.read()
    finally:
        connection.close()


def test_http_serves_the_client_and_nothing_else(tree, tmp_path):
    root, outside = tree
    marker = b"mh-mujoco-secret-marker"
    (tmp_path / "secret.txt").write_bytes(marker)
    app = ViewerApp(root, port=0, verbose=False)
    try:
        status, body = _get(app.port, "/")
        assert status == 200 and b"<html" in body.lower()
        secret = str(tmp_path / "secret.txt")
        for path in (
            "/../secret.txt",
            "/../../../../../../" + secret.lstrip("/"),
            "/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e" + secret,
            "/..%2f..%2f..%2f..%2f..%2f..%2f..%2f..%2f" + secret.lstrip("/").replace("/", "%2f"),
            "/..\\..\\..\\..\\..\\..\\..\\.." + secret.replace("/", "\\"),
            "/" + secret,
            "//" + secret.lstrip("/"),
            "/inner/good.rollout.npz",  # the viewer's own files are not served either
            "/a..b.rollout.npz",
            "/etc/passwd",
        ):
            status, body = _get(app.port, path)
            assert status != 200 or (marker not in body and b"root:" not in body), path
            assert not body.startswith(b"PK\x03\x04"), path
    finally:
        app.close()


# -- clients that connect and drop -----------------------------------------------------------
def _ws_url(port: int) -> str:
    return f"ws://127.0.0.1:{port}"


def _viser_protocol() -> str:
    import viser

    return f"viser-v{viser.__version__}"


def _camera_message() -> bytes:
    """What a browser sends first: viser counts a client as connected from its first camera."""
    import msgspec
    from viser._messages import ViewerCameraMessage

    message = ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(0.0, -2.0, 2.0),
        fov=1.0,
        near=0.01,
        far=100.0,
        image_height=480,
        image_width=640,
        look_at=(0.0, 0.0, 0.0),
        up_direction=(0.0, 0.0, 1.0),
    )
    return msgspec.msgpack.encode(message.as_serializable_dict())


def _connect(port: int):
    from websockets.sync.client import connect

    ws = connect(
        _ws_url(port),
        subprotocols=[_viser_protocol()],
        open_timeout=DEADLINE_S,
        close_timeout=0.5,  # after an abort the client's own close handshake cannot finish
    )
    ws.send(_camera_message())
    return ws


def _raw_client(port: int) -> socket.socket:
    """A websocket client on a bare socket (no library state to tear down when it vanishes)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=DEADLINE_S)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            f"Sec-WebSocket-Protocol: {_viser_protocol()}\r\n\r\n"
        ).encode()
    )
    reply = b""
    while b"\r\n\r\n" not in reply:
        chunk = sock.recv(4096)
        assert chunk, reply
        reply += chunk
    assert reply.startswith(b"HTTP/1.1 101"), reply[:100]
    payload, mask = _camera_message(), os.urandom(4)
    header = b"\x82" + (
        bytes([0x80 | len(payload)])
        if len(payload) < 126
        else bytes([0x80 | 126]) + struct.pack(">H", len(payload))
    )
    masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    sock.sendall(header + mask + masked)
    sock.recv(4096)  # the scene starts arriving
    return sock


def _abort(sock: socket.socket) -> None:
    """Close with a TCP reset: no websocket close frame, no FIN."""
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    sock.close()


def _drop_clients(port: int, rounds: int) -> None:
    from websockets.sync.client import connect

    for i in range(rounds):
        # a bare TCP connection, dropped at once or after half a request, or garbage
        for payload in (b"", b"GET / HTTP/1.1\r\nHost: x\r\n", b"\x16\x03\x01\xff garbage"):
            sock = socket.create_connection(("127.0.0.1", port), timeout=DEADLINE_S)
            if payload:
                sock.sendall(payload)
            _abort(sock) if i % 2 else sock.close()
        # a websocket upgrade dropped half-way
        sock = socket.create_connection(("127.0.0.1", port), timeout=DEADLINE_S)
        sock.sendall(
            b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
            + f"Sec-WebSocket-Protocol: {_viser_protocol()}\r\n\r\n".encode()
        )
        sock.recv(16)
        _abort(sock)
        # a viser client that registers (sends its camera), takes some messages and vanishes
        sock = _raw_client(port)
        _abort(sock) if i % 2 else sock.close()
        # clients that send what viser cannot decode: garbage bytes, text, a truncated message
        for junk in (b"\xc1\xc1\xc1", "hello", _camera_message()[:10]):
            with contextlib.suppress(Exception):
                ws = _connect(port)
                ws.send(junk)
                ws.recv(timeout=DEADLINE_S)
                ws.close()
        # a client of another viser version (the server refuses it)
        with contextlib.suppress(Exception):
            ws = connect(_ws_url(port), subprotocols=["viser-v0.0.0"], open_timeout=DEADLINE_S)
            ws.recv(timeout=DEADLINE_S)
            ws.close()


def _wait(predicate, what: str) -> None:
    deadline = time.monotonic() + DEADLINE_S
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_survives_clients_that_connect_and_drop(tree):
    app = ViewerApp(tree[0], port=0, verbose=False)
    try:
        _drop_clients(app.port, rounds=4)
        # registered clients that vanish are released
        clients = [_raw_client(app.port) for _ in range(3)]
        _wait(lambda: len(app.server.get_clients()) == 3, "three clients to register")
        for sock in clients:
            _abort(sock)
        _wait(lambda: len(app.server.get_clients()) == 0, "the dropped clients to be released")
        # a client that stops reading while the app keeps updating does not block the app
        stalled = _raw_client(app.port)
        worker = threading.Thread(
            target=lambda: [setattr(app.step_slider, "value", i % 30) for i in range(300)]
        )
        worker.start()
        worker.join(timeout=120)
        assert not worker.is_alive()
        _abort(stalled)
        _wait(lambda: len(app.server.get_clients()) == 0, "the dropped clients to be released")

        # the server still answers HTTP, and a new client gets the scene
        status, body = _get(app.port, "/")
        assert status == 200 and b"<html" in body.lower()
        with _connect(app.port) as ws:
            assert ws.recv(timeout=DEADLINE_S)
            _wait(lambda: len(app.server.get_clients()) == 1, "the new client")
            app.step_slider.value = 3  # reaches the live client
            assert ws.recv(timeout=DEADLINE_S)
        # and the app still works
        app.rollout_menu.value = "inner/good.rollout.npz"
        app.step_slider.value = 7
        assert "step 7 /" in app.panel.content and app.message.content == ""
    finally:
        app.close()
