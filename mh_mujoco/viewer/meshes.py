"""MjModel geoms -> triangle meshes (vertex and face arrays) for the web viewer.

Primitives (plane, sphere, capsule, ellipsoid, cylinder, box) are tessellated here; mesh geoms
come from `model.mesh_vert` / `model.mesh_face`. Each geom's mesh is expressed in its body's
frame (geom_pos, geom_quat applied), so a viewer node per body moves it with the body's pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

VISIBLE_GROUPS = (0, 1, 2)  # MuJoCo's default visible geom groups
DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # MuJoCo's default geom rgba (the material decides)
TEXTURED_RGBA = (0.45, 0.47, 0.5, 1.0)  # a textured material's stand-in colour


@dataclass(frozen=True)
class GeomMesh:
    """One geom as triangles in its body's frame.

    Attributes:
        geom: the geom id.
        body: the body id.
        name: the geom's name ("geom<id>" when unnamed).
        vertices: (V, 3) float32 metres, body frame.
        faces: (F, 3) uint32 vertex indices, counter-clockwise seen from outside.
        rgba: (4,) float colour in [0, 1].
    """

    geom: int
    body: int
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    rgba: np.ndarray


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """(4,) wxyz unit quaternion -> (3, 3) rotation matrix."""
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(quat, np.float64))
    return matrix.reshape(3, 3)


def box_mesh(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A box of half sizes (3,): (8, 3) vertices, (12, 3) faces."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return corners * np.asarray(half, float), faces


def _grid_faces(rows: int, cols: int, wrap: bool = True) -> np.ndarray:
    """Quads of a (rows, cols) vertex grid, split into triangles (columns wrap around)."""
    faces = []
    for r in range(rows - 1):
        for c in range(cols if wrap else cols - 1):
            a, b = r * cols + c, r * cols + (c + 1) % cols
            faces += [[a, b, a + cols], [b, b + cols, a + cols]]
    return np.array(faces, dtype=np.int64)


def sphere_mesh(
    radii: np.ndarray, rings: int = 12, segments: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere (an ellipsoid with radii (3,)); poles are degenerate rings."""
    theta = np.linspace(np.pi, 0, rings + 1)[:, None]  # from the south pole up
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)[None, :]
    vertices = np.stack(
        (
            np.sin(theta) * np.cos(phi),
            np.sin(theta) * np.sin(phi),
            np.cos(theta) * np.ones_like(phi),
        ),
        -1,
    ).reshape(-1, 3)
    return vertices * np.asarray(radii, float), _grid_faces(rings + 1, segments)


def capsule_mesh(
    radius: float, half_length: float, rings: int = 6, segments: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along z: two hemispheres joined by a cylinder."""
    south = np.linspace(np.pi, np.pi / 2, rings + 1)
    north = np.linspace(np.pi / 2, 0, rings + 1)
    theta = np.concatenate((south, north))[:, None]
    offset = np.concatenate((-np.full(rings + 1, half_length), np.full(rings + 1, half_length)))[
        :, None
    ]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)[None, :]
    vertices = np.stack(
        (
            radius * np.sin(theta) * np.cos(phi),
            radius * np.sin(theta) * np.sin(phi),
            (radius * np.cos(theta) + offset) * np.ones_like(phi),
        ),
        -1,
    ).reshape(-1, 3)
    return vertices, _grid_faces(2 * rings + 2, segments)


def cylinder_mesh(
    radius: float, half_length: float, segments: int = 24
) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder along z."""
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack((radius * np.cos(phi), radius * np.sin(phi)), -1)
    bottom = np.column_stack((ring, np.full(segments, -half_length)))
    top = np.column_stack((ring, np.full(segments, half_length)))
    vertices = np.concatenate((bottom, top, [[0, 0, -half_length], [0, 0, half_length]]))
    side = _grid_faces(2, segments)
    c0, c1 = 2 * segments, 2 * segments + 1
    caps = [[c0, (i + 1) % segments, i] for i in range(segments)]
    caps += [[c1, segments + i, segments + (i + 1) % segments] for i in range(segments)]
    return vertices, np.concatenate((side, np.array(caps)))


def plane_mesh(half_x: float, half_y: float) -> tuple[np.ndarray, np.ndarray]:
    """A quad in the z = 0 plane, facing +z."""
    vertices = np.array(
        [[-half_x, -half_y, 0], [half_x, -half_y, 0], [half_x, half_y, 0], [-half_x, half_y, 0]],
        float,
    )
    return vertices, np.array([[0, 1, 2], [0, 2, 3]])


def geom_local_mesh(
    model: mujoco.MjModel, geom: int, plane_extent: float = 10.0
) -> tuple[np.ndarray, np.ndarray] | None:
    """(V, 3), (F, 3) triangles of a geom in its own frame, or None for unsupported types.

    Args:
        plane_extent: the half size given to an infinite plane (size 0).
    """
    kind, size = int(model.geom_type[geom]), model.geom_size[geom]
    types = mujoco.mjtGeom
    if kind == types.mjGEOM_PLANE:
        return plane_mesh(size[0] or plane_extent, size[1] or plane_extent)
    if kind == types.mjGEOM_SPHERE:
        return sphere_mesh(np.full(3, size[0]))
    if kind == types.mjGEOM_ELLIPSOID:
        return sphere_mesh(size[:3])
    if kind == types.mjGEOM_CAPSULE:
        return capsule_mesh(size[0], size[1])
    if kind == types.mjGEOM_CYLINDER:
        return cylinder_mesh(size[0], size[1])
    if kind == types.mjGEOM_BOX:
        return box_mesh(size[:3])
    if kind == types.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        return model.mesh_vert[v0 : v0 + nv].astype(np.float64), model.mesh_face[
            f0 : f0 + nf
        ].astype(np.int64)
    return None


def geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The colour MuJoCo draws a geom with: its rgba, or its material's when rgba is default."""
    rgba = np.asarray(model.geom_rgba[geom], dtype=np.float64)
    material = int(model.geom_matid[geom])
    if material >= 0 and np.allclose(rgba, DEFAULT_RGBA):
        if int(model.mat_texid[material].max()) >= 0:
            return np.array(TEXTURED_RGBA)
        return np.asarray(model.mat_rgba[material], dtype=np.float64)
    return rgba


def geom_meshes(
    model: mujoco.MjModel, groups: tuple[int, ...] = VISIBLE_GROUPS, plane_extent: float = 10.0
) -> list[GeomMesh]:
    """Every visible geom (in `groups`, alpha > 0) as a GeomMesh in its body's frame."""
    meshes = []
    for geom in range(model.ngeom):
        if int(model.geom_group[geom]) not in groups:
            continue
        rgba = geom_rgba(model, geom)
        if rgba[3] <= 0:
            continue
        local = geom_local_mesh(model, geom, plane_extent)
        if local is None:
            continue
        vertices, faces = local
        rotation = quat_to_matrix(model.geom_quat[geom])
        vertices = vertices @ rotation.T + model.geom_pos[geom]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}"
        meshes.append(
            GeomMesh(
                geom=geom,
                body=int(model.geom_bodyid[geom]),
                name=name,
                vertices=vertices.astype(np.float32),
                faces=faces.astype(np.uint32),
                rgba=rgba,
            )
        )
    return meshes


def body_subtree(model: mujoco.MjModel, root: int) -> list[int]:
    """Body ids of `root` and all its descendants."""
    inside = {root}
    for body in range(root + 1, model.nbody):
        if int(model.body_parentid[body]) in inside:
            inside.add(body)
    return sorted(inside)


def site_meshes(model: mujoco.MjModel, groups: tuple[int, ...] = VISIBLE_GROUPS) -> list[GeomMesh]:
    """Visible box sites (the arena's translucent spawn and goal regions) as GeomMeshes.

    `geom` holds the site id; sites of other shapes and invisible ones (alpha 0) are skipped.
    """
    meshes = []
    for site in range(model.nsite):
        rgba = np.asarray(model.site_rgba[site], dtype=np.float64)
        box = int(model.site_type[site]) == mujoco.mjtGeom.mjGEOM_BOX
        if not box or rgba[3] <= 0 or int(model.site_group[site]) not in groups:
            continue
        vertices, faces = box_mesh(model.site_size[site])
        vertices = vertices @ quat_to_matrix(model.site_quat[site]).T + model.site_pos[site]
        name = "site_" + (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, site) or str(site))
        meshes.append(
            GeomMesh(
                geom=site,
                body=int(model.site_bodyid[site]),
                name=name,
                vertices=vertices.astype(np.float32),
                faces=faces.astype(np.uint32),
                rgba=rgba,
            )
        )
    return meshes
