"""Arenas: load and validate an arena MJCF, its XY footprints and a free-space grid.

An arena is one MJCF file that follows the conventions of `docs/ARENAS.md`: a plane `floor`,
a box site `bounds` (the playable rectangle), static bodies `walls` and `obstacles` holding
every collidable geom, optional box sites `spawn_region*` / `goal_region*`. `check_arena`
reports every violated rule by name; `load_arena` returns an `Arena` or raises `ArenaError`.
The rules on the built geometry (placement, room, reachability) are in `arena_rules.py`; the
data types (`Arena`, `ArenaIssue`) in `arena_types.py`, re-exported here.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco  # mh_mujoco/__init__.py has set MUJOCO_GL by now
import numpy as np
from scipy.spatial import ConvexHull  # the 2D hull of a mesh's footprint

from mh_mujoco.errors import UserError, display_path
from mh_mujoco.sim.arena_rules import SPAWN_CLEARANCE, check_convex, check_geometry, mesh_volumes
from mh_mujoco.sim.arena_types import Arena, ArenaIssue, Labels
from mh_mujoco.sim.arena_types import Report as _Report
from mh_mujoco.sim.grid import free_space_grid
from mh_mujoco.sim.rays import MARKER_GROUP, ROBOT_GROUP
from mh_mujoco.sim.robots import ROBOT_RADIUS  # the footprint of every robot kind

__all__ = [  # with the names docs/ARENAS.md imports from here
    "ROBOT_RADIUS",
    "SPAWN_CLEARANCE",
    "Arena",
    "ArenaError",
    "ArenaIssue",
    "check_arena",
    "free_space_grid",
    "load_arena",
    "mesh_volumes",
]

MIN_BOUNDS_SIZE = 1.0
"""Smallest playable width and depth (m)."""
_OBSTACLE_TYPES = {
    int(getattr(mujoco.mjtGeom, f"mjGEOM_{kind}"))
    for kind in ("BOX", "CYLINDER", "CAPSULE", "SPHERE", "ELLIPSOID", "MESH")
}
_POLYGON_SIDES = 16


class ArenaError(UserError):
    """An arena file that breaks rules; `str()` is one line, the first issue after the file name:
    "FILE: rule 'X': <element>: <message>", plus how many more there are and the command that
    lists them all."""

    def __init__(self, path: str | Path, issues: list[ArenaIssue]) -> None:
        shown = display_path(path)
        message = f"{shown}: {issues[0]}"
        if len(issues) > 1:
            message += f" (and {len(issues) - 1} more: `mh-mujoco check-arena {shown}` lists all)"
        super().__init__(message)
        self.path = Path(path)
        self.rule = issues[0].rule
        self.element = issues[0].element
        self.issues = issues


def check_arena(path: str | Path) -> list[ArenaIssue]:
    """Every rule the arena file violates; an empty list means it is valid. Never raises."""
    return _inspect(Path(path))[0]


def _inspect(path: Path) -> tuple[list[ArenaIssue], Arena | None]:
    """`_inspect_rules`, with anything unforeseen reported as an `mjcf` issue, not raised."""
    try:
        return _inspect_rules(path)
    except Exception as error:  # noqa: BLE001 - a bad file must never give a traceback
        message = f"could not inspect the model ({type(error).__name__}: {error})"
        return [ArenaIssue("mjcf", path.name, " ".join(message.split()))], None


def load_arena(path: str | Path) -> Arena:
    """Load and validate an arena file.

    Raises:
        ArenaError: naming the file and the first violated rule (all of them are in
            `error.issues`).
    """
    issues, arena = _inspect(Path(path))
    if issues or arena is None:
        raise ArenaError(path, issues)
    return arena


def _inspect_rules(path: Path) -> tuple[list[ArenaIssue], Arena | None]:
    """Run every rule; return the issues and, when there are none, the arena."""
    report = _Report()
    root = _parse_xml(path, report)
    if root is None:
        return report.issues, None
    _check_names(root, report)
    _check_mesh_files(root, path, report)
    if report.issues and report.issues[-1].rule == "mesh-file":
        return report.issues, None
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as error:
        message = " ".join(str(error).split())
        report.add("mjcf", path.name, f"MuJoCo cannot compile it: {message}")
        return report.issues, None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    _check_static(model, report)
    _check_floor(model, report)
    bounds = _find_bounds(model, report)
    obstacles, walls = _classify_geoms(model, report)
    spawn = _find_regions(model, "spawn_region", bounds, report)
    goal = _find_regions(model, "goal_region", bounds, report)
    if bounds is None or spawn is None or goal is None:
        return report.issues, None
    arena = Arena(
        path=path.resolve(),
        name=path.stem,
        bounds=bounds,
        spawn_regions=spawn,
        goal_regions=goal,
        obstacle_footprints=tuple(_footprint(model, data, g) for g in obstacles),
        wall_footprints=tuple(_footprint(model, data, g) for g in walls),
        obstacle_geom_names=tuple(model.geom(g).name for g in obstacles),
    )
    sites = [model.site(s).name for s in range(model.nsite)]
    labels = Labels(
        obstacles=tuple(_geom_label(model, g) for g in obstacles),
        walls=tuple(_geom_label(model, g) for g in walls),
        spawn=tuple(name for name in sites if name.startswith("spawn_region")),
        goal=tuple(name for name in sites if name.startswith("goal_region")),
    )
    check_geometry(arena, labels, report)
    return report.issues, (None if report.issues else arena)


def _parse_xml(path: Path, report: _Report) -> ET.Element | None:
    """Rules `file`, `xml` and the root half of `mjcf`."""
    if not path.is_file():
        report.add("file", str(path), "no such arena file; give the path of an MJCF .xml file")
        return None
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        report.add("xml", path.name, f"malformed XML ({error})")  # the text gives line, column
        return None
    if root.tag != "mujoco":
        report.add("mjcf", path.name, f"the root element is <{root.tag}>, expected <mujoco>")
        return None
    return root


def _check_names(root: ET.Element, report: _Report) -> None:
    """Rule `reserved-name`: `robot*` and `goal*` belong to the scene (but `goal_region*` sites)."""
    for element in root.iter():
        name = element.get("name", "")
        if element.tag == "site" and name.startswith("goal_region"):
            continue
        if name.startswith(("robot", "goal")):
            report.add(
                "reserved-name", f"{element.tag} '{name}'",
                "names starting with 'robot' or 'goal' are reserved for the scene "
                "(only sites may be named 'goal_region*'); rename it",
            )  # fmt: skip


def _check_mesh_files(root: ET.Element, path: Path, report: _Report) -> None:
    """Rule `mesh-file`: every `<mesh file=...>` exists (resolved as MuJoCo does)."""
    mesh_dir = asset_dir = ""
    for compiler in root.iter("compiler"):
        mesh_dir = compiler.get("meshdir", mesh_dir)
        asset_dir = compiler.get("assetdir", asset_dir)
    base = path.parent / (mesh_dir or asset_dir)
    for mesh in root.iter("mesh"):
        file = mesh.get("file")
        if file is None or (base / file).is_file():
            continue
        label = f"mesh '{mesh.get('name', Path(file).stem)}'"
        report.add("mesh-file", label, f"mesh file '{file}' not found (looked in {base.resolve()})")


def _check_static(model: mujoco.MjModel, report: _Report) -> None:
    """Rule `static`: no joints, actuators or mocap bodies; the scene adds the robots."""
    for joint in range(model.njnt):
        body = model.body(model.jnt_bodyid[joint]).name
        report.add(
            "static", f"joint '{model.joint(joint).name}' in body '{body}'",
            "an arena is static: remove joints and freejoints (robots are added by the scene)",
        )  # fmt: skip
    for actuator in range(model.nu):
        report.add("static", f"actuator '{model.actuator(actuator).name}'", "remove actuators")
    for body in np.flatnonzero(model.body_mocapid >= 0):
        report.add("static", f"body '{model.body(body).name}'", "remove mocap bodies")


def _check_floor(model: mujoco.MjModel, report: _Report) -> None:
    """Rule `floor`: a plane geom named `floor` in worldbody."""
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if floor < 0:
        message = "no geom named 'floor'; add <geom name='floor' type='plane'/> to worldbody"
    elif model.geom_type[floor] != mujoco.mjtGeom.mjGEOM_PLANE or model.geom_bodyid[floor]:
        message = "must be a geom of type 'plane' directly in worldbody"
    else:
        return
    report.add("floor", "geom 'floor'", message)


def _box_site(model: mujoco.MjModel, name: str, rule: str, report: _Report) -> np.ndarray | None:
    """(2, 2) rectangle of an axis-aligned box site in worldbody, or None (issue reported)."""
    site = model.site(name)
    if model.site_bodyid[site.id] != 0 or model.site_type[site.id] != mujoco.mjtGeom.mjGEOM_BOX:
        report.add(rule, f"site '{name}'", "must be a site of type 'box' directly in worldbody")
        return None
    if not np.allclose(model.site_quat[site.id], [1, 0, 0, 0], atol=1e-9):
        report.add(rule, f"site '{name}'", "must be axis aligned: remove its quat/euler/axisangle")
        return None
    centre, half = model.site_pos[site.id, :2], model.site_size[site.id, :2]
    return np.array([centre - half, centre + half])


def _find_bounds(model: mujoco.MjModel, report: _Report) -> np.ndarray | None:
    """Rule `bounds`: the box site `bounds`, at least 1 m x 1 m."""
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "bounds") < 0:
        report.add(
            "bounds", "site 'bounds'",
            "no site named 'bounds'; add <site name='bounds' type='box' size='2 2 0.01'/> "
            "to worldbody (pos x y and size[0], size[1] give the playable rectangle)",
        )  # fmt: skip
        return None
    bounds = _box_site(model, "bounds", "bounds", report)
    if bounds is not None and np.any(bounds[1] - bounds[0] < MIN_BOUNDS_SIZE - 1e-9):
        size = bounds[1] - bounds[0]
        report.add(
            "bounds", "site 'bounds'",
            f"playable area {size[0]:g} x {size[1]:g} m is below {MIN_BOUNDS_SIZE:g} m x "
            f"{MIN_BOUNDS_SIZE:g} m",
        )  # fmt: skip
        return None
    return bounds


def _find_regions(
    model: mujoco.MjModel, prefix: str, bounds: np.ndarray | None, report: _Report
) -> np.ndarray | None:
    """Rule `region`: (R, 2, 2) box sites named `prefix*` inside bounds; the bounds if none."""
    regions, ok = [], True
    for site in range(model.nsite):
        name = model.site(site).name
        if not name.startswith(prefix):
            continue
        region = _box_site(model, name, "region", report)
        if region is None:
            ok = False
        elif bounds is not None and (
            np.any(region[0] < bounds[0] - 1e-9) or np.any(region[1] > bounds[1] + 1e-9)
        ):
            report.add(
                "region", f"site '{name}'",
                f"spans {region.round(3).tolist()}, not inside the bounds {bounds.round(3).tolist()}",
            )  # fmt: skip
            ok = False
        else:
            regions.append(region)
    if not ok or bounds is None:
        return None
    return np.array(regions) if regions else bounds[None].copy()


def _geom_label(model: mujoco.MjModel, geom: int) -> str:
    """A readable name for a geom, also when it has none."""
    name = model.geom(geom).name
    body = model.body(model.geom_bodyid[geom]).name or "world"
    return f"geom '{name}'" if name else f"geom #{geom} (unnamed, in body '{body}')"


def _classify_geoms(model: mujoco.MjModel, report: _Report) -> tuple[list[int], list[int]]:
    """Rules `stray-geom`, `obstacle-type`, `obstacle-collision`, `obstacle-name`, `mesh-convex`.

    Returns:
        Obstacle geom ids and wall geom ids (collidable geoms of those bodies).
    """
    top = np.arange(model.nbody)  # the direct child of worldbody above each body
    while np.any(model.body_parentid[top] != 0):
        top = np.where(model.body_parentid[top] != 0, model.body_parentid[top], top)
    groups: dict[str, list[int]] = {"obstacles": [], "walls": []}
    for geom in range(model.ngeom):
        contype, conaffinity = model.geom_contype[geom], model.geom_conaffinity[geom]
        if contype == 0 and conaffinity == 0 or model.geom(geom).name == "floor":
            continue  # visual-only geoms are fine anywhere; the floor has its own rule
        body = model.geom_bodyid[geom]
        group = model.body(top[body]).name if body else ""
        label = _geom_label(model, geom)
        if group not in groups:
            report.add(
                "stray-geom", label,
                "collidable geoms must be in the body 'obstacles' or 'walls' (direct children "
                "of worldbody); or make it visual-only with contype='0' conaffinity='0'",
            )  # fmt: skip
            continue
        if int(model.geom_type[geom]) not in _OBSTACLE_TYPES:
            kind = mujoco.mjtGeom(model.geom_type[geom]).name.removeprefix("mjGEOM_").lower()
            report.add(
                "obstacle-type", label,
                f"type '{kind}' is not allowed in '{group}'; use box, cylinder, sphere, "
                "capsule, ellipsoid or a convex mesh",
            )  # fmt: skip
            continue
        if not (contype & 1 and conaffinity & 1):
            report.add(
                "obstacle-collision", label,
                f"contype={contype} conaffinity={conaffinity} cannot collide with robots; "
                "both need bit 1 set (the default contype='1' conaffinity='1')",
            )  # fmt: skip
        if int(model.geom_group[geom]) in (ROBOT_GROUP, MARKER_GROUP):
            report.add(
                "geom-group", label,
                f"group={model.geom_group[geom]} is kept for robots ({ROBOT_GROUP}) and markers "
                f"({MARKER_GROUP}), which range sensors tell apart from obstacles; use group 0 "
                "(the default) or 3-5",
            )  # fmt: skip
        if group == "obstacles" and not model.geom(geom).name:
            report.add(
                "obstacle-name", label,
                "obstacle geoms need a name (it is reported with obstacle hits), e.g. name='rock_1'",
            )  # fmt: skip
        if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
            check_convex(model, geom, label, report)
        groups[group].append(geom)
    return groups["obstacles"], groups["walls"]


def _footprint(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> np.ndarray:
    """(P, 2) counter-clockwise XY convex polygon containing the geom's projection."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    centre, rotation = data.geom_xpos[geom], data.geom_xmat[geom].reshape(3, 3)
    angles = 2 * np.pi * np.arange(_POLYGON_SIDES) / _POLYGON_SIDES
    circle = np.column_stack([np.cos(angles), np.sin(angles)]) / np.cos(np.pi / _POLYGON_SIDES)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        points = centre[:2] + (signs * size) @ rotation.T[:, :2]
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        vertices = model.mesh_vert[start : start + count].astype(np.float64)
        points = centre[:2] + vertices @ rotation.T[:, :2]
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:  # two end discs, circumscribed 16-gons
        rim = size[0] * circle @ rotation[:, :2].T  # (16, 3) in the disc plane
        ends = centre + np.outer([-1.0, 1.0], size[1] * rotation[:, 2])
        points = (ends[:, None, :] + rim[None]).reshape(-1, 3)[:, :2]
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # two end spheres project to circles
        ends = centre + np.outer([-1.0, 1.0], size[1] * rotation[:, 2])
        points = (ends[:, None, :2] + size[0] * circle[None]).reshape(-1, 2)
    else:  # sphere, ellipsoid: the projected ellipse is L @ unit circle, L L^T = P R S^2 R^T P^T
        semi = size if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID else np.full(3, size[0])
        shape = (rotation[:2] * semi**2) @ rotation[:2].T
        points = centre[:2] + circle @ np.linalg.cholesky(shape).T
    hull = ConvexHull(points)
    return points[hull.vertices].copy()  # scipy orders 2D hull vertices counter-clockwise
