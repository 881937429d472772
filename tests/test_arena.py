"""Arena conventions: every shipped arena is valid; every broken case fails with its rule."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from mh_mujoco.sim.arena import (  # noqa: E402
    ROBOT_RADIUS,
    SPAWN_CLEARANCE,
    ArenaError,
    check_arena,
    load_arena,
)
from mh_mujoco.sim.grid import free_space_grid, region_mask, signed_distance  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ARENAS = sorted((ROOT / "assets" / "arenas").glob("*.xml"))
DATA = Path(__file__).resolve().parent / "data" / "arenas"

SMALL_ARENA = """<mujoco>
  <worldbody>
    {floor}
    {bounds}
    {extra}
    <body name="obstacles">{obstacles}</body>
  </worldbody>
</mujoco>
"""
FLOOR = '<geom name="floor" type="plane" size="2 2 0.1"/>'
BOUNDS = '<site name="bounds" type="box" size="2 2 0.01"/>'


def small_arena(
    tmp_path: Path, floor: str = FLOOR, bounds: str = BOUNDS, extra: str = "", obstacles: str = ""
) -> Path:
    """Write a 4 m x 4 m arena (bounds [-2, 2]^2) with the given pieces; return its path."""
    path = tmp_path / "arena.xml"
    text = SMALL_ARENA.format(floor=floor, bounds=bounds, extra=extra, obstacles=obstacles)
    path.write_text(text)
    return path


def test_shipped_arenas_exist() -> None:
    names = {path.stem for path in ARENAS}
    assert {"low", "mid", "high", "warehouse"} <= names


def _box_site(root: ET.Element, name: str) -> np.ndarray:
    site = root.find(f".//site[@name='{name}']")
    assert site is not None
    centre = np.array(site.get("pos", "0 0 0").split(), dtype=float)[:2]
    half = np.array(site.get("size").split(), dtype=float)[:2]
    return np.array([centre - half, centre + half])


@pytest.mark.parametrize("path", ARENAS, ids=[path.stem for path in ARENAS])
def test_shipped_arena_is_valid(path: Path) -> None:
    assert check_arena(path) == []
    arena = load_arena(path)
    assert arena.name == path.stem
    root = ET.parse(path).getroot()
    np.testing.assert_allclose(arena.bounds, _box_site(root, "bounds"))
    assert arena.bounds.shape == (2, 2) and arena.bounds.dtype == np.float64
    for prefix, regions in (
        ("spawn_region", arena.spawn_regions),
        ("goal_region", arena.goal_regions),
    ):
        names = [site.get("name") for site in root.iter("site")]
        expected = [_box_site(root, n) for n in names if n.startswith(prefix)]
        np.testing.assert_allclose(regions, np.array(expected).reshape(-1, 2, 2))
    obstacles = root.find("./worldbody/body[@name='obstacles']")
    geoms = [] if obstacles is None else list(obstacles.iter("geom"))
    collidable = [g for g in geoms if (g.get("contype"), g.get("conaffinity")) != ("0", "0")]
    assert len(arena.obstacle_footprints) == len(collidable) == len(arena.obstacle_geom_names)
    assert arena.obstacle_geom_names == tuple(g.get("name") for g in collidable)
    assert len(arena.wall_footprints) == 4
    for polygon in arena.obstacle_footprints + arena.wall_footprints:
        assert polygon.ndim == 2 and polygon.shape[1] == 2 and len(polygon) >= 3
        x, y = polygon.T
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # counter-clockwise
    grid = free_space_grid(arena, SPAWN_CLEARANCE)
    assert (grid.free & region_mask(grid, arena.spawn_regions)).sum() >= 4
    assert (grid.free & region_mask(grid, arena.goal_regions)).sum() >= 4


def test_paper_arenas_grow_in_complexity() -> None:
    counts = [
        len(load_arena(ROOT / f"assets/arenas/{n}.xml").obstacle_footprints)
        for n in ("low", "mid", "high")
    ]
    assert counts[0] == 0 and 3 <= counts[1] <= 5 and 10 <= counts[2] <= 20


# (rule, element named in the message, pieces of the small arena)
BROKEN_INLINE = {
    "no-floor": ("floor", "floor", {"floor": ""}),
    "floor-not-plane": (
        "floor",
        "floor",
        {"floor": '<geom name="floor" type="box" size="2 2 .1"/>'},
    ),
    "no-bounds": ("bounds", "bounds", {"bounds": ""}),
    "rotated-bounds": (
        "bounds",
        "bounds",
        {"bounds": '<site name="bounds" type="box" size="2 2 .01" euler="0 0 30"/>'},
    ),
    "tiny-bounds": (
        "bounds",
        "bounds",
        {"bounds": '<site name="bounds" type="box" size=".3 2 .01"/>'},
    ),
    "cannot-collide": (
        "obstacle-collision",
        "ghost_rock",
        {"obstacles": '<geom name="ghost_rock" type="box" size=".1 .1 .1" contype="0"/>'},
    ),
    "unnamed-obstacle": (
        "obstacle-name",
        "unnamed",
        {"obstacles": '<geom type="box" size=".1 .1 .1"/>'},
    ),
    "plane-obstacle": (
        "obstacle-type",
        "slab",
        {"obstacles": '<geom name="slab" type="plane" size="1 1 .1"/>'},
    ),
    "stray-geom": (
        "stray-geom",
        "loose_box",
        {"extra": '<geom name="loose_box" type="box" pos=".5 0 .1" size=".1 .1 .1"/>'},
    ),
    "stray-body": (
        "stray-geom",
        "crate",
        {"extra": '<body name="props"><geom name="crate" type="box" size=".1 .1 .1"/></body>'},
    ),
    "joint": (
        "static",
        "hinge",
        {
            "extra": '<body name="door"><joint name="hinge"/><geom type="box" size=".1 .1 .1" contype="0" conaffinity="0"/></body>'
        },
    ),
    "freejoint": (
        "static",
        "loose",
        {
            "extra": '<body name="ball"><freejoint name="loose"/><geom type="sphere" size=".1" contype="0" conaffinity="0"/></body>'
        },
    ),
    "reserved-robot": ("reserved-name", "robot_0", {"extra": '<site name="robot_0"/>'}),
    "reserved-goal": (
        "reserved-name",
        "goal_marker",
        {"obstacles": '<geom name="goal_marker" type="box" size=".1 .1 .1"/>'},
    ),
    "region-outside": (
        "region",
        "spawn_region",
        {"extra": '<site name="spawn_region" type="box" pos="1.9 0 0" size=".3 .3 .01"/>'},
    ),
    "region-rotated": (
        "region",
        "goal_region_a",
        {"extra": '<site name="goal_region_a" type="box" size=".3 .3 .01" euler="0 0 45"/>'},
    ),
    "spawn-cramped": (  # a 0.1 m strip of the region is left free: room for 3 robots, not 4
        "spawn-room",
        "spawn_region",
        {
            "extra": '<site name="spawn_region" type="box" pos="0 -1.5 0" size=".4 .3 .01"/>',
            "obstacles": '<geom name="block" type="box" pos=".2 -1.5 .1" size=".4 .4 .1"/>',
        },
    ),
    "spawn-covered": (
        "region-blocked",
        "spawn_region",
        {
            "extra": '<site name="spawn_region" type="box" pos="0 -1.5 0" size=".4 .3 .01"/>',
            "obstacles": '<geom name="block" type="box" pos="0 -1.5 .1" size=".6 .5 .1"/>',
        },
    ),
    "one-goal-region-covered": (  # the other region has room: only the covered one is reported
        "region-blocked",
        "goal_region_b",
        {
            "extra": '<site name="goal_region_a" type="box" pos="-1 1.5 0" size=".5 .3 .01"/>'
            '<site name="goal_region_b" type="box" pos="1 1.5 0" size=".3 .3 .01"/>',
            "obstacles": '<geom name="crate" type="box" pos="1.1 1.5 .1" size=".4 .4 .1"/>',
        },
    ),
    "region-on-the-edge": (  # no obstacle, but every spot is within 0.12 m of the bounds
        "region-blocked",
        "spawn_region",
        {"extra": '<site name="spawn_region" type="box" pos="0 -1.95 0" size="1 .05 .01"/>'},
    ),
    "obstacle-outside": (  # the reported case: x = 3 in a 4 m x 4 m arena
        "outside-bounds",
        "far_rock",
        {"obstacles": '<geom name="far_rock" type="box" pos="3 0 .1" size=".1 .1 .1"/>'},
    ),
    "wall-outside": (
        "outside-bounds",
        "far_wall",
        {
            "extra": '<body name="walls">'
            '<geom name="far_wall" type="box" pos="2.3 0 .15" size=".05 2 .15"/></body>'
        },
    ),
    "goal-walled-off": (
        "reachable",
        "goal_region",
        {
            "extra": '<site name="spawn_region" type="box" pos="0 -1.5 0" size="1.9 .4 .01"/>'
            '<site name="goal_region" type="box" pos="0 1.5 0" size="1.9 .4 .01"/>',
            "obstacles": '<geom name="divider" type="box" pos="0 0 .1" size="2 .05 .1"/>',
        },
    ),
    "obstacle-in-robot-group": (  # range sensors would take it for a robot
        "geom-group",
        "odd_group",
        {"obstacles": '<geom name="odd_group" type="box" pos="0 0 .1" size=".1 .1 .1" group="1"/>'},
    ),
    "compile-error": (
        "mjcf",
        "arena.xml",
        {"obstacles": '<geom name="odd" type="box" size=".1 .1 .1" bogus="1"/>'},
    ),
}


# what the message of the newer rules says to do (case: fragment)
FIXES = {
    "spawn-covered": "'block' covers 100% of it, leaving no spot with room for a robot",
    "one-goal-region-covered": "move it out of it, or move or enlarge the region",
    "region-on-the-edge": "move it away from the edges or enlarge it",
    "obstacle-outside": "footprint spans x 2.90..3.10, y -0.10..0.10; the bounds are x "
    "-2.00..2.00, y -2.00..2.00), so no robot can meet it: move it inside",
    "wall-outside": "is 0.25 m outside the playable rectangle",
}


@pytest.mark.parametrize("case", sorted(BROKEN_INLINE))
def test_broken_inline_arena(tmp_path: Path, case: str) -> None:
    rule, element, pieces = BROKEN_INLINE[case]
    path = small_arena(tmp_path, **pieces)
    issues = check_arena(path)
    assert {issue.rule for issue in issues} == {rule}, [str(i) for i in issues]
    assert len(issues) == 1 or rule not in FIXES, [str(i) for i in issues]
    assert element in str(issues[0]) and FIXES.get(case, "") in issues[0].message
    with pytest.raises(ArenaError) as raised:
        load_arena(path)
    assert raised.value.rule == rule and element in raised.value.element
    assert isinstance(raised.value, ValueError)
    # one line, naming the file first (the CLI prints it after `error: `)
    assert "\n" not in str(raised.value)
    assert str(raised.value).startswith(f"{path}: rule '{rule}': ")


def test_placement_tolerances(tmp_path: Path) -> None:
    # an obstacle half outside the bounds and walls hugging them, 0 and 0.05 m off, are fine
    obstacles = '<geom name="edge_rock" type="box" pos="2 0 .1" size=".2 .2 .1"/>'
    walls = (
        '<body name="walls"><geom type="box" pos="2.05 0 .15" size=".05 2 .15"/>'
        '<geom type="box" pos="-2.1 0 .15" size=".05 2 .15"/></body>'
    )
    assert check_arena(small_arena(tmp_path, extra=walls, obstacles=obstacles)) == []
    # just past the tolerance (0.1 m): the wall is reported, by number when it has no name
    walls = walls.replace("-2.1 0", "-2.16 0")
    issues = check_arena(small_arena(tmp_path, extra=walls, obstacles=obstacles))
    assert [(i.rule, i.element) for i in issues] == [
        ("outside-bounds", "geom #2 (unnamed, in body 'walls')")
    ]
    assert "0.11 m outside" in issues[0].message


def test_load_error_names_the_file_and_counts_the_rest(tmp_path: Path) -> None:
    path = small_arena(tmp_path, floor="", extra='<site name="robot_a"/>')
    with pytest.raises(ArenaError) as raised:
        load_arena(path)
    assert str(raised.value).startswith(f"{path}: rule 'reserved-name': site 'robot_a': ")
    assert str(raised.value).endswith(f"(and 1 more: `mh-mujoco check-arena {path}` lists all)")
    assert len(raised.value.issues) == 2 and raised.value.path == path


@pytest.mark.parametrize(
    ("file", "rule", "element", "message"),
    [
        ("malformed.xml", "xml", "malformed.xml", "line 5"),
        ("missing_mesh.xml", "mesh-file", "ghost", "does_not_exist.obj"),
        ("nonconvex_mesh.xml", "mesh-convex", "corner_block", "split it into convex pieces"),
    ],
)
def test_broken_file_arena(file: str, rule: str, element: str, message: str) -> None:
    issues = check_arena(DATA / file)
    assert [issue.rule for issue in issues] == [rule], [str(i) for i in issues]
    assert element in issues[0].element and message in issues[0].message
    if rule == "mesh-convex":
        assert "'ell'" in issues[0].element  # the mesh is named as well as the geom


def test_convex_mesh_fixture_is_valid() -> None:
    assert check_arena(DATA / "convex_mesh.xml") == []


def test_not_mjcf_root(tmp_path: Path) -> None:
    path = tmp_path / "robot.xml"
    path.write_text("<robot name='r2'/>")
    issues = check_arena(path)
    assert [issue.rule for issue in issues] == ["mjcf"] and "<robot>" in issues[0].message


def test_missing_file(tmp_path: Path) -> None:
    issues = check_arena(tmp_path / "nope.xml")
    assert [issue.rule for issue in issues] == ["file"] and "nope.xml" in str(issues[0])


def test_several_issues_are_all_reported(tmp_path: Path) -> None:
    path = small_arena(tmp_path, floor="", extra='<site name="robot_a"/>')
    assert {issue.rule for issue in check_arena(path)} == {"floor", "reserved-name"}


def test_visual_geoms_and_goal_region_names_are_allowed(tmp_path: Path) -> None:
    extra = (
        '<geom name="decal" type="box" pos="0 0 .001" size=".3 .3 .001" contype="0" conaffinity="0"/>'
        '<site name="goal_region_top" type="box" pos="0 1.5 0" size="1 .3 .01"/>'
    )
    arena = load_arena(small_arena(tmp_path, extra=extra))
    assert arena.obstacle_footprints == () and arena.goal_regions.shape == (1, 2, 2)
    np.testing.assert_allclose(arena.spawn_regions, arena.bounds[None])  # default: the bounds


def test_free_space_grid_by_hand(tmp_path: Path) -> None:
    # Bounds [-1, 1]^2, one 0.2 m box obstacle at (0.5, 0) rotated 45 degrees, no walls.
    obstacles = '<geom name="box" type="box" pos=".5 0 .1" size=".1 .1 .1" euler="0 0 45"/>'
    bounds = '<site name="bounds" type="box" size="1 1 .01"/>'
    arena = load_arena(small_arena(tmp_path, bounds=bounds, obstacles=obstacles))
    (footprint,) = arena.obstacle_footprints
    np.testing.assert_allclose(np.abs(footprint - [0.5, 0]).max(axis=0), [0.1 * 2**0.5] * 2)
    grid = free_space_grid(arena, clearance=ROBOT_RADIUS, resolution=0.05)
    assert grid.free.shape == (40, 40) and grid.free.dtype == bool
    np.testing.assert_allclose(grid.origin, [-0.975, -0.975])
    assert not grid.is_free(np.array([0.5, 0.0]))  # the obstacle's centre
    assert grid.is_free(np.array([0.0, 0.0]))  # 0.5 m away
    # A corner of the diamond is at x = 0.5 - 0.141; clearance 0.1 blocks x > 0.259 on y = 0.
    assert grid.is_free(np.array([0.225, 0.025])) and not grid.is_free(np.array([0.275, 0.025]))
    # Clearance from the bounds: centres within 0.1 m of x = 1 are not free.
    assert grid.is_free(np.array([0.875, 0.625])) and not grid.is_free(np.array([0.925, 0.625]))
    assert not grid.is_free(np.array([1.5, 0.0]))  # outside the bounds
    points = np.array([[[-0.975, -0.975], [0.525, 0.025]]])
    cells = grid.cell_of(points)
    assert cells.shape == (1, 2, 2) and cells.tolist() == [[[0, 0], [20, 30]]]
    np.testing.assert_allclose(grid.centre_of(cells), points)
    assert grid.cell_of(np.array([9.0, -9.0])).tolist() == [0, 39]  # clipped
    mask = region_mask(grid, np.array([[[-1.0, -1.0], [0.0, 0.0]]]))
    assert mask.shape == (40, 40) and mask.sum() == 20 * 20


def test_footprints_circumscribe_round_geoms(tmp_path: Path) -> None:
    obstacles = (
        '<geom name="drum" type="cylinder" pos="-1 0 .2" size=".15 .2"/>'
        '<geom name="log" type="capsule" pos="1 0 .1" size=".1 .3" euler="0 90 0"/>'
        '<geom name="ball" type="sphere" pos="0 1 .1" size=".1"/>'
        '<geom name="egg" type="ellipsoid" pos="0 -1 .1" size=".3 .1 .1" euler="0 0 90"/>'
    )
    arena = load_arena(small_arena(tmp_path, obstacles=obstacles))
    drum, log, ball, egg = arena.obstacle_footprints
    assert len(drum) == 16
    angles = np.linspace(0, 2 * np.pi, 50)
    circle = np.column_stack([np.cos(angles), np.sin(angles)])
    assert np.all(signed_distance([-1, 0] + 0.15 * circle, drum) <= 1e-9)  # contains the disc
    assert np.all(signed_distance([-1, 0] + 0.16 * circle, drum) > 0)  # and is tight
    np.testing.assert_allclose(log[:, 0].min(), 0.6, atol=0.01)  # lying along x: 0.6 to 1.4
    np.testing.assert_allclose(log[:, 0].max(), 1.4, atol=0.01)
    assert np.all(signed_distance([0, 1] + 0.1 * circle, ball) <= 1e-9)
    np.testing.assert_allclose(np.ptp(egg, axis=0), [0.2, 0.6], rtol=0.03)  # rotated 90 degrees


def test_signed_distance() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    points = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [0.5, 0.9]])
    np.testing.assert_allclose(signed_distance(points, square), [-0.5, 1.0, 2**0.5, -0.1])


def test_geodesic_distance_goes_round_walls() -> None:
    from mh_mujoco.sim.grid import FreeSpaceGrid, geodesic_distance

    # 10 x 20 cells of 0.1 m; a wall at column 10 from row 0 to 7 leaves a gap in rows 8-9;
    # columns 15-19 of row 9 are walled off from the rest (no diagonal way in either)
    free = np.ones((10, 20), dtype=bool)
    free[:8, 10] = False
    free[8, 14:] = free[9, 14] = False
    grid = FreeSpaceGrid(origin=np.zeros(2), resolution=0.1, free=free, clearance=0.1)
    sources = np.zeros_like(free)
    sources[0, 0] = True
    distance = geodesic_distance(grid, sources)
    np.testing.assert_allclose(distance[0, :10], 0.1 * np.arange(10))  # straight along row 0
    np.testing.assert_allclose(distance[8, 8], 0.8 * 2**0.5)  # the diagonal
    # round the wall's end: 8 diagonal steps to (8, 8), 2 along to (8, 10), 1 diagonal back up
    # to (7, 11), then 7 straight up to (0, 11)
    np.testing.assert_allclose(distance[0, 11], 0.1 * (9 * 2**0.5 + 2 + 7))
    assert np.isinf(distance[0, 10]) and np.isinf(distance[9, 19])  # blocked; cut off
    sources[5, 15] = True  # a second source: the nearest one counts
    assert geodesic_distance(grid, sources)[0, 11] < distance[0, 11]
    assert np.isinf(geodesic_distance(grid, np.zeros_like(free))).all()
