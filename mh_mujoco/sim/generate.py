"""Generated arenas: random layouts of walls with doors, pillar fields and aisles, as MJCF.

`draw_layout(rng, style, meshes)` places the pieces of one layout (`Layout`, plain data) and
`layout_xml(layout, name)` composes it with `mujoco.MjSpec` into an arena file's text that
follows docs/ARENAS.md. Every layout has the paper arenas' playable bounds (x, y in [-2, 2],
walled), spawn region (y in [-1.9, -1.1]) and goal region (y in [0.6, 1.9]); obstacles stand
between and among them, with passages of at least `MIN_PASSAGE` m. Mesh obstacles embed the
vertices of the convex meshes of `assets/meshes/`, so a file is self-contained (no mesh
files to find) and the same layout gives the same bytes wherever it is written.

Whether a layout is playable (rules, episode length, the scripted heuristic) is decided above
the simulation layer: `mh_mujoco.arenas.generate_arena`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

STYLES = ("doors", "pillars", "aisles", "mixed")
"""doors: one or two walls across the arena, each with one to three doors; pillars: a field of
pillars; aisles: warehouse-like shelf rows with a cross aisle, some aisle ends blocked; mixed: a
wall with two doors low down and scattered obstacles above it."""
MESHES_DIR = Path(__file__).resolve().parents[2] / "assets" / "meshes"
MESH_NAMES = ("pillar_hex", "prism_tri", "wedge", "crate", *(f"rock_{i}" for i in range(6)))
"""The shipped convex meshes a layout may use (with `meshes=True`)."""
BOUNDS = ((-2.0, -2.0), (2.0, 2.0))
SPAWN_REGION = ((-1.9, -1.9), (1.9, -1.1))
GOAL_REGION = ((-1.9, 0.6), (1.9, 1.9))
"""The paper arenas' (low, mid, high) playable rectangle and regions, [[x0, y0], [x1, y1]]."""
MIN_PASSAGE = 0.5
"""m: the narrowest gap a layout leaves between two pieces or a piece and the bounds (robots are
0.2 m discs; docs/ARENAS.md asks for passages of at least 0.45 m)."""
LOWEST_OBSTACLE_Y = -0.95
"""No piece reaches below this y: the spawn region (y <= -1.1) stays open."""
WALL_THICKNESS = 0.1
WALL_HEIGHT = 0.3
SHELF_DEPTH = 0.3
SHELF_HEIGHT = 0.6
DECIMALS = 3
"""Positions and sizes are rounded to millimetres."""


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle: centre (x, y) and half sizes (sx, sy, sz), on the floor."""

    name: str
    x: float
    y: float
    sx: float
    sy: float
    sz: float


@dataclass(frozen=True)
class Round:
    """An obstacle with a round keep-out: a cylinder (`mesh` None) of radius `radius`, or a
    mesh turned by `yaw` degrees whose vertices lie within `radius` of (x, y)."""

    name: str
    x: float
    y: float
    radius: float
    height: float
    mesh: str | None = None
    yaw: float = 0.0


@dataclass
class Layout:
    """The obstacles of one generated arena (walls around the bounds are always added)."""

    style: str
    boxes: list[Box] = field(default_factory=list)
    rounds: list[Round] = field(default_factory=list)
    keep_clear: list[tuple[float, float, float]] = field(default_factory=list)
    """(x, y, r) discs no further piece may enter (the doors), beyond the pieces themselves."""

    def gap(self, x: float, y: float, radius: float) -> float:
        """m of free space between a disc and the nearest piece or keep-clear disc."""
        gaps = [math.inf]
        for box in self.boxes:
            dx = max(abs(x - box.x) - box.sx, 0.0)
            dy = max(abs(y - box.y) - box.sy, 0.0)
            gaps.append(math.hypot(dx, dy) - radius)
        for other in self.rounds:
            gaps.append(math.hypot(x - other.x, y - other.y) - radius - other.radius)
        for cx, cy, cr in self.keep_clear:
            gaps.append(math.hypot(x - cx, y - cy) - radius - cr)
        return min(gaps)


def mesh_vertices(name: str) -> np.ndarray:
    """(V, 3) vertices of a shipped mesh, as its OBJ file writes them."""
    lines = (MESHES_DIR / f"{name}.obj").read_text().splitlines()
    return np.array([[float(v) for v in line.split()[1:4]] for line in lines if line[:2] == "v "])


def _mesh_extent(name: str) -> tuple[float, float]:
    """(radius, height): the largest XY distance of the mesh's vertices from its origin, its top."""
    vertices = mesh_vertices(name)
    return float(np.linalg.norm(vertices[:, :2], axis=1).max()), float(vertices[:, 2].max())


def _r(value: float) -> float:
    return round(float(value), DECIMALS)


def draw_layout(rng: np.random.Generator, style: str, meshes: bool = False) -> Layout:
    """One random layout of `style` (one of STYLES); `meshes` adds pieces of the shipped meshes.

    Args:
        rng: the only source of randomness.
        style: one of STYLES.
        meshes: use the convex meshes of assets/meshes/ for pillars, clutter and crates
            (otherwise cylinders and boxes only).
    """
    if style not in STYLES:
        raise ValueError(f"unknown style {style!r}; valid: {', '.join(STYLES)}")
    layout = Layout(style=style)
    if style == "doors":
        walls = int(rng.integers(1, 3))
        rows = (
            [rng.uniform(-0.6, 0.3)]
            if walls == 1
            else [rng.uniform(-0.7, -0.4), rng.uniform(0.1, 0.45)]
        )
        for index, y in enumerate(rows):
            doors = int(rng.integers(1, 4)) if walls == 1 else int(rng.integers(2, 4))
            _door_wall(rng, layout, f"wall_{index}", y, doors)
        if meshes:
            _scatter(
                rng, layout, int(rng.integers(2, 5)), (-0.85, 1.8), meshes=True, prefix="clutter"
            )
    elif style == "pillars":
        _scatter(
            rng,
            layout,
            int(rng.integers(8, 14)),
            (-0.85, 1.8),
            meshes,
            prefix="pillar",
            pillars=True,
        )
    elif style == "aisles":
        _aisles(rng, layout, meshes)
    else:  # mixed
        _door_wall(rng, layout, "wall_0", rng.uniform(-0.65, -0.3), 2)
        _scatter(rng, layout, int(rng.integers(4, 8)), (0.0, 1.8), meshes, prefix="clutter")
    return layout


def _door_wall(rng: np.random.Generator, layout: Layout, name: str, y: float, doors: int) -> None:
    """A wall across the bounds at `y` with `doors` openings 0.5-0.7 m wide (box segments)."""
    (x0, _), (x1, _) = BOUNDS
    for _ in range(200):
        widths = rng.uniform(0.5, 0.7, size=doors)
        centres = np.sort(rng.uniform(x0 + 0.3, x1 - 0.3, size=doors))
        edges = np.column_stack([centres - widths / 2, centres + widths / 2])
        if edges[0, 0] >= x0 and edges[-1, 1] <= x1 and np.all(edges[1:, 0] - edges[:-1, 1] >= 0.4):
            break
    else:  # pragma: no cover - 200 rejections in a row do not happen at these widths
        raise RuntimeError("could not place the doors")
    y = _r(y)
    starts = [x0, *edges[:, 1]]
    ends = [*edges[:, 0], x1]
    for part, (start, end) in enumerate(zip(starts, ends, strict=True)):
        if end - start < 0.05:
            continue  # a door at the very edge of the bounds
        layout.boxes.append(
            Box(f"{name}_{part}", _r((start + end) / 2), y, _r((end - start) / 2),
                WALL_THICKNESS / 2, WALL_HEIGHT / 2)
        )  # fmt: skip
    for left, right in edges:
        layout.keep_clear.append((_r((left + right) / 2), y, 0.3))


def _round_piece(
    rng: np.random.Generator, meshes: bool, pillar: bool
) -> tuple[float, float, str | None]:
    """(radius, height, mesh or None) of a random round piece."""
    if meshes:
        choices = ("pillar_hex", "rock_0", "rock_1", "rock_4") if pillar else MESH_NAMES
        mesh = str(choices[int(rng.integers(len(choices)))])
        radius, height = _mesh_extent(mesh)
        return radius, height, mesh
    low, high = (0.08, 0.16) if pillar else (0.1, 0.22)
    return float(rng.uniform(low, high)), 0.4, None


def _scatter(
    rng: np.random.Generator,
    layout: Layout,
    count: int,
    band: tuple[float, float],
    meshes: bool,
    prefix: str,
    pillars: bool = False,
) -> None:
    """Place up to `count` round pieces (or small boxes) in the y `band`, MIN_PASSAGE apart from
    every other piece, the doors and the bounds."""
    (bx0, by0), (bx1, by1) = BOUNDS
    placed = 0
    for _ in range(60 * count):
        if placed == count:
            break
        radius, height, mesh = _round_piece(rng, meshes, pillars)
        box = not pillars and not meshes and rng.uniform() < 0.4
        if box:
            sx, sy = rng.uniform(0.1, 0.25, size=2)
            radius = float(math.hypot(sx, sy))  # the keep-out of its corners
        x = rng.uniform(bx0 + radius + MIN_PASSAGE, bx1 - radius - MIN_PASSAGE)
        y = rng.uniform(
            max(band[0], LOWEST_OBSTACLE_Y) + radius, min(band[1], by1 - radius - MIN_PASSAGE)
        )
        if layout.gap(x, y, radius) < MIN_PASSAGE:
            continue
        name = f"{prefix}_{placed}"
        if box:
            layout.boxes.append(Box(name, _r(x), _r(y), _r(sx), _r(sy), 0.2))
        else:
            yaw = _r(rng.uniform(0, 360)) if mesh else 0.0
            layout.rounds.append(Round(name, _r(x), _r(y), _r(radius), _r(height), mesh, yaw))
        placed += 1


def _aisles(rng: np.random.Generator, layout: Layout, meshes: bool) -> None:
    """Shelf rows along y with aisles 0.5-0.8 m wide, a cross aisle, crates at some aisle ends."""
    (x0, _), (x1, _) = BOUNDS
    rows = int(rng.integers(3, 5))
    aisle = (x1 - x0 - rows * SHELF_DEPTH) / (rows + 1)
    front = rng.uniform(-0.85, -0.55)
    back = rng.uniform(1.2, 1.45)
    cross = rng.uniform(0.05, 0.75)
    cross_width = rng.uniform(0.5, 0.7)
    for row in range(rows):
        jitter = rng.uniform(-0.05, 0.05) if aisle > 0.6 else 0.0
        x = x0 + aisle * (row + 1) + SHELF_DEPTH * (row + 0.5) + jitter
        low_top = cross - cross_width / 2 + rng.uniform(-0.1, 0.1)
        high_bottom = low_top + cross_width
        for part, (start, end) in enumerate(((front, low_top), (high_bottom, back))):
            if end - start < 0.2:
                continue
            layout.boxes.append(
                Box(f"shelf_{row}_{part}", _r(x), _r((start + end) / 2), SHELF_DEPTH / 2,
                    _r((end - start) / 2), SHELF_HEIGHT / 2)
            )  # fmt: skip
    blockers = int(rng.integers(0, 3))
    gaps = rng.permutation(rows + 1)[:blockers]  # aisle i lies left of row i
    for index, gap_index in enumerate(gaps):
        x = x0 + aisle * (gap_index + 0.5) + SHELF_DEPTH * gap_index
        radius, height = _mesh_extent("crate") if meshes else (0.2, 0.4)
        at_front = rng.uniform() < 0.5
        end_y = max(front, LOWEST_OBSTACLE_Y + radius) if at_front else back
        name = f"crate_{index}"
        if meshes:
            layout.rounds.append(
                Round(name, _r(x), _r(end_y), _r(radius), _r(height), "crate", _r(rng.uniform(-15, 15)))
            )  # fmt: skip
        else:
            half = min(0.2, aisle / 2 - 0.02)
            layout.boxes.append(Box(name, _r(x), _r(end_y), _r(half), 0.2, 0.2))


def layout_xml(layout: Layout, name: str, comment: str = "") -> str:
    """The MJCF text of a layout's arena (composed with mujoco.MjSpec; docs/ARENAS.md's rules)."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    if comment:
        spec.comment = comment
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.headlight.specular = [0, 0, 0]
    texture = spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=512, height=512, rgb1=[0.62, 0.64, 0.66], rgb2=[0.54, 0.56, 0.58],
    )  # fmt: skip
    floor = spec.add_material(name="floor", texrepeat=[8, 8])
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name
    spec.add_material(name="wall", rgba=[0.25, 0.27, 0.3, 1])
    spec.add_material(name="barrier", rgba=[0.35, 0.38, 0.45, 1])
    spec.add_material(name="rock", rgba=[0.55, 0.45, 0.35, 1])
    for mesh in sorted({piece.mesh for piece in layout.rounds if piece.mesh}):
        spec.add_mesh(name=mesh, uservert=mesh_vertices(mesh).reshape(-1).tolist())
    world = spec.worldbody
    world.add_light(name="sun", pos=[1, -1, 6], dir=[-0.2, 0.2, -1], diffuse=[0.5, 0.5, 0.5],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)  # fmt: skip
    world.add_camera(name="top", pos=[0, 0, 6.5], quat=[1, 0, 0, 0])
    box, plane = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_PLANE
    world.add_geom(name="floor", type=plane, size=[2.5, 2.5, 0.1], material="floor")
    (x0, y0), (x1, y1) = BOUNDS
    centre, half = [(x0 + x1) / 2, (y0 + y1) / 2], [(x1 - x0) / 2, (y1 - y0) / 2]
    world.add_site(
        name="bounds", type=box, pos=[*centre, 0.001], size=[*half, 0.001], rgba=[0, 0, 0, 0]
    )
    for site, ((rx0, ry0), (rx1, ry1)), rgba in (
        ("spawn_region", SPAWN_REGION, [0.2, 0.4, 0.9, 0.25]),
        ("goal_region", GOAL_REGION, [0.2, 0.8, 0.3, 0.25]),
    ):
        world.add_site(
            name=site, type=box, pos=[(rx0 + rx1) / 2, (ry0 + ry1) / 2, 0.002],
            size=[(rx1 - rx0) / 2, (ry1 - ry0) / 2, 0.001], rgba=rgba,
        )  # fmt: skip
    walls = world.add_body(name="walls")
    t = WALL_THICKNESS / 2
    for wall, pos, size in (
        ("wall_north", [centre[0], y1 + t, 0.15], [half[0] + 2 * t, t, 0.15]),
        ("wall_south", [centre[0], y0 - t, 0.15], [half[0] + 2 * t, t, 0.15]),
        ("wall_east", [x1 + t, centre[1], 0.15], [t, half[1], 0.15]),
        ("wall_west", [x0 - t, centre[1], 0.15], [t, half[1], 0.15]),
    ):
        walls.add_geom(name=wall, type=box, pos=pos, size=size, material="wall")
    obstacles = world.add_body(name="obstacles")
    for block in layout.boxes:
        obstacles.add_geom(
            name=block.name, type=box, pos=[block.x, block.y, block.sz],
            size=[block.sx, block.sy, block.sz], material="barrier",
        )  # fmt: skip
    for piece in layout.rounds:
        if piece.mesh is None:
            obstacles.add_geom(
                name=piece.name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                pos=[piece.x, piece.y, piece.height / 2], size=[piece.radius, piece.height / 2, 0],
                material="rock",
            )  # fmt: skip
        else:
            half_yaw = math.radians(piece.yaw) / 2
            obstacles.add_geom(
                name=piece.name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=piece.mesh,
                pos=[piece.x, piece.y, 0], quat=[math.cos(half_yaw), 0, 0, math.sin(half_yaw)],
                material="rock",
            )  # fmt: skip
    spec.compile()  # raises ValueError on a layout MuJoCo refuses (a bug, not a user's mistake)
    return spec.to_xml()
