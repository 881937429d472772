"""Rollout files from a stranger: crafted archives are refused with one line, read nothing
outside themselves and never exhaust memory; a seeded fuzz of byte flips and truncations of a
good rollout and a good checkpoint is refused cleanly or reads back the same data.

Every crafted file is built here, in a temporary directory, from a good rollout.
"""

from __future__ import annotations

import importlib.util
import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from mh_mujoco.cli import main
from mh_mujoco.record import RolloutError, read_rollout

MIB = 2**20
TOOLS = Path(__file__).resolve().parents[1] / "tools"


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A good 2-episode rollout of the mid arena (meshes as assets)."""
    path = tmp_path_factory.mktemp("good") / "good.rollout.npz"
    argv = ["rollout", "spread_mid", "--policy", "heuristic", "--episodes", "2", "--out", str(path)]
    assert main(argv) == 0
    return path


def members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {name: zf.read(name) for name in zf.namelist()}


def write_zip(path: Path, content: dict[str, bytes], big: dict[str, int] | None = None) -> Path:
    """A zip of `content`, plus members of `big[name]` zero bytes written in chunks."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in content.items():
            zf.writestr(name, data)
        for name, size in (big or {}).items():
            with zf.open(name, "w", force_zip64=True) as stream:
                chunk = bytes(4 * MIB)
                for start in range(0, size, len(chunk)):
                    stream.write(chunk[: min(len(chunk), size - start)])
    return path


def crafted(good: Path, tmp_path: Path, name: str, change) -> Path:
    """A copy of `good` whose members `change(content)` edits in place."""
    content = members(good)
    change(content)
    return write_zip(tmp_path / f"{name}.rollout.npz", content)


def header_of(content: dict[str, bytes]) -> dict:
    return json.loads(content["header.json"])


def set_header(content: dict[str, bytes], **changes) -> None:
    content["header.json"] = json.dumps(header_of(content) | changes).encode()


def mesh_file(content: dict[str, bytes]) -> str:
    return header_of(content)["assets"][0]


def scene_with(content: dict[str, bytes], old: str, new: str) -> None:
    scene = content["scene.xml"].decode()
    assert old in scene
    content["scene.xml"] = scene.replace(old, new, 1).encode()


def refuses(path: Path, capsys, fragment: str, **kwargs) -> None:
    """read_rollout refuses `path` naming `fragment`, and so do render and view --export."""
    with pytest.raises(RolloutError, match=fragment):
        read_rollout(path, **kwargs).load_model()
    for argv in (
        ["render", str(path), "--out", str(path.with_suffix(".mp4"))],
        ["view", str(path), "--export", str(path.with_suffix(".html"))],
    ):
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: "), err
        assert "Traceback" not in err[0]
    assert not path.with_suffix(".html").exists() and not path.with_suffix(".mp4").exists()


def test_a_mesh_outside_the_file_is_never_read(good, tmp_path, capsys):
    secret = tmp_path / "secret.obj"
    secret.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")

    def absolute(content):
        scene_with(content, f'file="{mesh_file(content)}"', f'file="{secret}"')

    def dotted(content):
        scene_with(content, f'file="{mesh_file(content)}"', 'file="../secret.obj"')

    for name, change in (("absolute", absolute), ("dotted", dotted)):
        refuses(crafted(good, tmp_path, name, change), capsys, "not one of the file's own assets")


def test_an_include_or_a_directory_attribute_is_refused(good, tmp_path, capsys):
    outside = tmp_path / "outside.xml"
    outside.write_text("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")

    def include(content):
        scene_with(content, "<worldbody>", f'<include file="{outside}"/><worldbody>')

    def meshdir(content):
        scene_with(content, '<compiler angle="degree"/>', '<compiler angle="degree" meshdir="/"/>')

    refuses(crafted(good, tmp_path, "include", include), capsys, "<include>")
    refuses(crafted(good, tmp_path, "meshdir", meshdir), capsys, "meshdir")


def test_asset_names_with_paths_and_entities_are_refused(good, tmp_path, capsys):
    def dotted_asset(content):
        set_header(content, assets=["../../etc/passwd"])

    def entity(content):
        content["scene.xml"] = b'<!DOCTYPE m [<!ENTITY a "b">]>' + content["scene.xml"]

    def replicate(content):
        scene_with(content, "<worldbody>", '<worldbody><replicate count="100000000">')
        scene_with(content, "</worldbody>", "</replicate></worldbody>")

    def texture(content):
        scene_with(content, 'width="512" height="512"', 'width="100000" height="100000"')

    refuses(crafted(good, tmp_path, "asset", dotted_asset), capsys, "not a plain file name")
    refuses(crafted(good, tmp_path, "entity", entity), capsys, "DOCTYPE")
    refuses(crafted(good, tmp_path, "replicate", replicate), capsys, "<replicate>")
    refuses(crafted(good, tmp_path, "texture", texture), capsys, "texture width")


def test_a_zip_bomb_is_refused_before_it_is_decompressed(good, tmp_path, capsys, monkeypatch):
    content = members(good)
    header = header_of(content)
    # an honest-looking header for a huge qpos: 600 MiB against the 512 MiB default
    episodes = 600 * MIB // (header["nq"] * (header["steps"] + 1) * 8)
    set_header(content, episodes=episodes)
    del content["arrays/qpos.npy"]
    bomb = write_zip(tmp_path / "bomb.rollout.npz", content, big={"arrays/qpos.npy": 600 * MIB})
    assert bomb.stat().st_size < 5 * MIB
    opened = []
    real_open = zipfile.ZipFile.open
    monkeypatch.setattr(
        zipfile.ZipFile,
        "open",
        lambda self, name, *a, **k: opened.append(name) or real_open(self, name, *a, **k),
    )
    with pytest.raises(RolloutError, match="over the limit of 512 MiB"):
        read_rollout(bomb)
    assert [getattr(n, "filename", n) for n in opened] == ["header.json"]
    monkeypatch.undo()
    refuses(bomb, capsys, "over the limit")


def test_members_that_lie_about_their_shape_are_refused(good, tmp_path, capsys):
    def huge_npy_header(content):  # the npy header declares 10^12 elements, the size does not
        array = np.lib.format.read_array(io.BytesIO(content["arrays/success.npy"]))
        fake = io.BytesIO()
        np.lib.format.write_array_header_1_0(
            fake, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
        )
        content["arrays/success.npy"] = fake.getvalue() + array.tobytes()

    def scene_bomb(content):
        content["scene.xml"] = content["scene.xml"] + b" " * (17 * MIB)

    def wrong_size(content):
        content["arrays/qpos.npy"] = content["arrays/qpos.npy"] + bytes(1 * MIB)

    refuses(crafted(good, tmp_path, "npy", huge_npy_header), capsys, "the header says")
    refuses(crafted(good, tmp_path, "scene", scene_bomb), capsys, "over its limit")
    refuses(crafted(good, tmp_path, "size", wrong_size), capsys, "declares")
    twice = tmp_path / "twice.rollout.npz"
    write_zip(twice, members(good))
    with pytest.warns(UserWarning), zipfile.ZipFile(twice, "a") as zf:
        zf.writestr("header.json", members(good)["header.json"])
    refuses(twice, capsys, "appears twice")


@pytest.mark.parametrize(
    "changes, fragment",
    [
        ({"episodes": "2"}, "must be an integer"),
        ({"episodes": -1}, "out of range"),
        ({"num_robots": True}, "must be an integer"),
        ({"steps": 2**40}, "out of range"),
        ({"control_dt": "fast"}, "finite number"),
        ({"bounds": [[0, 0], [0, 0]]}, "bounds"),
        ({"robot_bodies": [999, 0, 1]}, "body ids"),
        ({"body_names": "abc"}, "must be a list"),
        ({"horizons": [0, 5]}, "horizons"),
    ],
)
def test_header_values_that_are_not_what_they_claim_are_refused(
    good, tmp_path, capsys, changes, fragment
):
    path = crafted(good, tmp_path, "header", lambda c: set_header(c, **changes))
    refuses(path, capsys, fragment)


def test_unlisted_members_are_never_read(good, tmp_path, monkeypatch):
    content = members(good)
    extra = write_zip(tmp_path / "extra.rollout.npz", content, big={"unlisted.bin": 600 * MIB})
    opened = []
    real_open = zipfile.ZipFile.open
    monkeypatch.setattr(
        zipfile.ZipFile,
        "open",
        lambda self, name, *a, **k: (
            opened.append(getattr(name, "filename", name)) or real_open(self, name, *a, **k)
        ),
    )
    rollout = read_rollout(extra)
    assert "unlisted.bin" not in opened
    assert np.array_equal(rollout.arrays["qpos"], read_rollout(good).arrays["qpos"])


def test_the_cap_is_a_flag(good, tmp_path, capsys):
    with pytest.raises(RolloutError, match="over the limit of 0.01 MiB"):
        read_rollout(good, max_mib=0.01)
    out = tmp_path / "ok.html"
    for argv in (
        ["view", str(good), "--export", str(out)],
        ["render", str(good), "--out", str(tmp_path / "ok.gif"), "--episode", "0"],
    ):
        capsys.readouterr()
        assert main([*argv, "--max-rollout-mib", "0.01"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "raise it with --max-rollout-mib" in err[0]
    assert main(["view", str(good), "--export", str(out), "--max-rollout-mib", "64"]) == 0


def test_the_viewer_dropdown_refuses_a_crafted_file_with_its_line(good, tmp_path):
    from mh_mujoco.viewer.app import ViewerApp

    root = tmp_path / "shared"
    root.mkdir()
    (root / "a_good.rollout.npz").write_bytes(good.read_bytes())
    content = members(good)
    scene_with(content, f'file="{mesh_file(content)}"', 'file="/etc/hostname"')
    write_zip(root / "b_bad.rollout.npz", content)
    app = ViewerApp(root, port=0, verbose=False)
    try:
        app.rollout_menu.value = "b_bad.rollout.npz"
        assert "cannot open" in app.message.content
        assert "not one of the file's own assets" in app.message.content
        assert app.rollout.path.name == "a_good.rollout.npz"
    finally:
        app.close()


def load_fuzz_tool():
    spec = importlib.util.spec_from_file_location("fuzz_files", TOOLS / "fuzz_files.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FUZZ_CASES = 160  # CI's size; `python tools/fuzz_files.py --cases 1000` gives the published figures


def test_fuzzed_rollouts_are_refused_or_read_the_same(good, tmp_path):
    fuzz = load_fuzz_tool()
    counts = fuzz.fuzz(
        good.read_bytes(), ".rollout.npz", fuzz.read_rollout_data, FUZZ_CASES, 20261220, tmp_path
    )
    assert counts["failures"] == [] and counts["tried"] == FUZZ_CASES
    assert counts["refused"] + counts["same"] == FUZZ_CASES
    assert counts["refused"] > FUZZ_CASES // 2, counts  # most flips land in deflated data


def test_fuzzed_checkpoints_are_refused_or_load_the_same(tmp_path):
    run = tmp_path / "run"
    argv = ["train", "spread_low", "--algo", "maddpg", "--episodes", "8", "--num-envs", "8"]
    assert main([*argv, "--out", str(run), "--no-progress"]) == 0
    checkpoint = sorted((run / "checkpoints").glob("ckpt_*.pt"))[-1]
    fuzz = load_fuzz_tool()
    counts = fuzz.fuzz(
        checkpoint.read_bytes(), ".pt", fuzz.read_checkpoint_data, FUZZ_CASES, 7, tmp_path
    )
    assert counts["failures"] == [] and counts["tried"] == FUZZ_CASES
    assert counts["refused"] > FUZZ_CASES // 2, counts
