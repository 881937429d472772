"""`mh-mujoco make-arena`: generated layouts follow the arena rules, a seed gives the same
bytes, and a layout the scripted heuristic cannot solve is refused with nothing written.

The heuristic check runs on fewer episodes here (`CHECK_EPISODES` patched) to keep the file
fast; the 95 % rule and its refusal are the command's own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mh_mujoco.arenas as arenas
from mh_mujoco.cli import build_parser, main
from mh_mujoco.sim.arena import check_arena, load_arena
from mh_mujoco.sim.generate import (
    BOUNDS,
    GOAL_REGION,
    LOWEST_OBSTACLE_Y,
    SPAWN_REGION,
    STYLES,
    Box,
    Layout,
    draw_layout,
    layout_xml,
)
from mh_mujoco.task import ARENAS_DIR

FEW_EPISODES = 16


@pytest.fixture
def few_episodes(monkeypatch):
    monkeypatch.setattr(arenas, "CHECK_EPISODES", FEW_EPISODES)


def narrow_door_layout() -> Layout:
    """A wall across the arena with one 0.3 m door: it passes every arena rule and the length
    check (the grid's 0.12 m clearance fits through), but three 0.2 m robots jam in it."""
    half = 0.15
    return Layout(
        style="doors",
        boxes=[
            Box("wall_0_0", (-2 - half) / 2, 0.0, (2 - half) / 2, 0.05, 0.15),
            Box("wall_0_1", (2 + half) / 2, 0.0, (2 - half) / 2, 0.05, 0.15),
        ],
    )


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("meshes", [False, True], ids=["primitives", "meshes"])
def test_every_style_passes_check_arena(tmp_path, style, meshes):
    files = []
    for seed in range(4):
        layout = draw_layout(np.random.default_rng([seed, 0]), style, meshes)
        assert layout.boxes or layout.rounds, "a layout without obstacles"
        path = tmp_path / f"{style}_{seed}.xml"
        path.write_text(layout_xml(layout, path.stem))
        assert check_arena(path) == [], path.read_text()
        files.append(path.read_text())
        arena = load_arena(path)
        assert len(arena.obstacle_footprints) == len(layout.boxes) + len(layout.rounds)
        lowest = min(footprint[:, 1].min() for footprint in arena.obstacle_footprints)
        assert lowest >= LOWEST_OBSTACLE_Y - 0.01  # the spawn region's side stays open
        if meshes and layout.rounds:
            assert 'type="mesh"' in files[-1]
    assert len(set(files)) == len(files), "two seeds drew the same layout"


def test_generated_arenas_share_the_paper_bounds_and_regions(tmp_path):
    path = tmp_path / "doors_0.xml"
    path.write_text(layout_xml(draw_layout(np.random.default_rng(0), "doors"), "doors_0"))
    generated, paper = load_arena(path), load_arena(ARENAS_DIR / "high.xml")
    np.testing.assert_allclose(generated.bounds, paper.bounds)
    np.testing.assert_allclose(generated.spawn_regions, paper.spawn_regions)
    np.testing.assert_allclose(generated.goal_regions, paper.goal_regions)
    np.testing.assert_allclose(generated.bounds, BOUNDS)
    np.testing.assert_allclose(generated.spawn_regions[0], SPAWN_REGION)
    np.testing.assert_allclose(generated.goal_regions[0], GOAL_REGION)


def test_same_seed_same_bytes_other_seed_other_file(tmp_path, few_episodes, capsys):
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        code = main(["make-arena", "--seed", str(seed), "--style", "pillars", "--out",
                     str(tmp_path / f"{name}.xml")])  # fmt: skip
        assert code == 0
    a, b, c = ((tmp_path / f"{name}.xml").read_bytes() for name in "abc")
    assert a == b
    assert a != c
    assert check_arena(tmp_path / "a.xml") == []
    out = capsys.readouterr().out
    assert out.count("wrote ") == 3 and f"of {FEW_EPISODES} check episodes" in out


def test_count_writes_one_file_per_seed(tmp_path, few_episodes):
    out = tmp_path / "arenas"
    code = main(["make-arena", "--seed", "10", "--count", "2", "--style", "mixed", "--meshes",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["mixed_10.xml", "mixed_11.xml"]
    for path in out.iterdir():
        assert check_arena(path) == []
    single = tmp_path / "single.xml"
    assert main(["make-arena", "--seed", "11", "--style", "mixed", "--meshes",
                 "--out", str(single)]) == 0  # fmt: skip
    assert single.read_bytes() == (out / "mixed_11.xml").read_bytes()


def test_an_arena_the_heuristic_cannot_solve_is_refused(
    tmp_path, few_episodes, monkeypatch, capsys
):
    path = tmp_path / "narrow.xml"
    path.write_text(layout_xml(narrow_door_layout(), "narrow"))
    assert check_arena(path) == []  # the rules let it through: the heuristic check refuses it
    check = arenas.check_playable(path)
    assert not check.ok and check.heuristic_success < arenas.MIN_HEURISTIC_SUCCESS
    assert check.farthest_goal_m < check.reach_m  # not the length check either

    draws = []

    def blocked(rng, style, meshes=False):
        draws.append(style)
        return narrow_door_layout()

    monkeypatch.setattr(arenas, "draw_layout", blocked)
    out = tmp_path / "refused.xml"
    code = main(
        ["make-arena", "--seed", "1", "--style", "doors", "--tries", "2", "--out", str(out)]
    )
    assert code == 2
    assert len(draws) == 2  # every try was drawn and checked
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("error: no playable doors arena in 2 draws of seed 1")
    assert "heuristic solves" in err[0] and "below 95 %" in err[0]
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [path]  # no temp file left either


def test_a_closed_wall_breaks_a_rule_and_is_refused(tmp_path, few_episodes):
    layout = Layout(style="doors", boxes=[Box("wall_0_0", 0.0, 0.0, 2.0, 0.05, 0.15)])
    path = tmp_path / "closed.xml"
    path.write_text(layout_xml(layout, "closed"))
    check = arenas.check_playable(path)
    assert not check.ok and check.heuristic_success is None
    assert "rule 'reachable'" in check.reason


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seed", "0", "--out", "x.txt"], "--out must be an .xml file"),
        (["--seed", "0", "--count", "2", "--out", "x.xml"], "writes N files into a directory"),
        (["--seed", "0", "--out", "missing_dir/x.xml"], "does not exist"),
    ],
)
def test_bad_options_give_one_error_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(["make-arena", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "mine.xml"
    out.write_text("keep")
    assert main(["make-arena", "--seed", "0", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert out.read_text() == "keep"


def test_the_parser_offers_every_style():
    parser = build_parser()
    args = parser.parse_args(["make-arena", "--seed", "0", "--out", "x.xml"])
    assert args.style == "mixed"
    action = next(
        a
        for sub in parser._subparsers._group_actions
        for name, p in sub.choices.items()
        if name == "make-arena"
        for a in p._actions
        if a.dest == "style"
    )
    assert tuple(action.choices) == STYLES


def test_a_draw_is_reproducible():
    first = draw_layout(np.random.default_rng([5, 1]), "aisles", meshes=True)
    second = draw_layout(np.random.default_rng([5, 1]), "aisles", meshes=True)
    assert first == second
    assert draw_layout(np.random.default_rng([5, 2]), "aisles", meshes=True) != first
    with pytest.raises(ValueError, match="valid: doors, pillars, aisles, mixed"):
        draw_layout(np.random.default_rng(0), "maze")


def test_files_are_self_contained(tmp_path):
    """Mesh vertices are embedded: a generated file moved anywhere still loads."""
    layout = draw_layout(np.random.default_rng([2, 0]), "pillars", meshes=True)
    moved = tmp_path / "deep" / "er"
    moved.mkdir(parents=True)
    path = moved / "pillars_2.xml"
    path.write_text(layout_xml(layout, "pillars_2"))
    assert "file=" not in path.read_text()
    assert check_arena(path) == []
    assert Path(path).stat().st_size > 0
