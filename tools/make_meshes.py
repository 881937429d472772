"""Write the convex obstacle meshes of `assets/meshes/` and the non-convex test mesh.

Deterministic: every random shape uses its own fixed seed, so each run writes byte-identical
files. Run from anywhere:

    python tools/make_meshes.py

Outputs (OBJ, metres, z up, the base of each solid at z = 0, centred at x = y = 0):

- `assets/meshes/rock_0.obj` .. `rock_5.obj`: convex hulls of seeded random points on a
  squashed ellipsoid, 0.2-0.45 m across and 0.3-0.5 m tall.
- `assets/meshes/pillar_hex.obj`: hexagonal pillar, circumradius 0.17 m, 0.5 m tall.
- `assets/meshes/prism_tri.obj`: triangular prism (equilateral, 0.4 m side), 0.4 m tall.
- `assets/meshes/wedge.obj`: a ramp-like wedge, 0.4 x 0.3 m base, 0.35 m tall at its back.
- `assets/meshes/crate.obj`: a crate with bevelled edges, 0.4 x 0.4 x 0.4 m.
- `tests/data/nonconvex_L.obj`: an L-shaped extrusion (deliberately NOT convex).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

ROOT = Path(__file__).resolve().parents[1]
MESH_DIR = ROOT / "assets" / "meshes"
TEST_DATA_DIR = ROOT / "tests" / "data"


def hull_faces(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of points, triangulated, with outward (counter-clockwise) winding.

    Args:
        vertices: (V, 3) points.

    Returns:
        (V', 3) hull vertices (unused points dropped) and (F, 3) int faces indexing them.
    """
    hull = ConvexHull(vertices)
    faces = hull.simplices.copy()
    centre = vertices[hull.vertices].mean(axis=0)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    inward = np.einsum("fi,fi->f", normals, a - centre) < 0
    faces[inward] = faces[inward][:, ::-1]
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces]


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray, comment: str) -> None:
    """Write a triangle mesh as OBJ (1-based indices, 6 decimals).

    Args:
        path: output file.
        vertices: (V, 3) float.
        faces: (F, 3) int, 0-based.
        comment: one header line.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {comment}", "# written by tools/make_meshes.py; do not edit by hand"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path.relative_to(ROOT)}: {len(vertices)} vertices, {len(faces)} faces")


def rock(seed: int) -> np.ndarray:
    """Random points on a squashed ellipsoid, resting on z = 0.

    Args:
        seed: fixed seed of this rock.

    Returns:
        (V, 3) points whose convex hull is the rock.
    """
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(48, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = directions * rng.uniform(0.85, 1.0, size=(48, 1))
    points[:, 2] = np.maximum(points[:, 2], -0.5)  # a flat-ish underside to rest on
    # Scale to the target size: 0.2-0.45 m across in x and y, 0.3-0.5 m tall.
    target = np.array([rng.uniform(0.22, 0.42), rng.uniform(0.22, 0.42), rng.uniform(0.3, 0.5)])
    points = (points - points.min(axis=0)) / np.ptp(points, axis=0) * target
    points[:, :2] -= target[:2] / 2
    return points


def extrusion(polygon: np.ndarray, height: float) -> np.ndarray:
    """Vertices of a straight prism over a convex XY polygon.

    Args:
        polygon: (P, 2) polygon corners.
        height: prism height in metres.

    Returns:
        (2P, 3) corners at z = 0 and z = height.
    """
    bottom = np.column_stack([polygon, np.zeros(len(polygon))])
    top = np.column_stack([polygon, np.full(len(polygon), height)])
    return np.vstack([bottom, top])


def regular_polygon(sides: int, radius: float, phase: float = 0.0) -> np.ndarray:
    """(sides, 2) corners of a regular polygon of circumradius `radius`."""
    angles = phase + 2 * np.pi * np.arange(sides) / sides
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


def bevelled_square(half: float, bevel: float) -> np.ndarray:
    """(8, 2) corners of a square of half-width `half` with its corners cut by `bevel`."""
    a, b = half, half - bevel
    return np.array([[a, -b], [a, b], [b, a], [-b, a], [-a, b], [-a, -b], [-b, -a], [b, -a]])


def nonconvex_l() -> tuple[np.ndarray, np.ndarray]:
    """An L-shaped extrusion (0.6 x 0.6 m outline, 0.2 m thick arms, 0.3 m tall).

    Returns:
        (12, 3) vertices and (20, 3) outward-wound triangle faces.
    """
    outline = np.array(
        [[0.0, 0.0], [0.6, 0.0], [0.6, 0.2], [0.2, 0.2], [0.2, 0.6], [0.0, 0.6]]
    )  # counter-clockwise seen from +z
    outline -= 0.3
    n = len(outline)
    vertices = extrusion(outline, 0.3)
    # Caps: fan-free triangulation of the L into two convex pieces (0,1,2,3) and (0,3,4,5).
    cap = [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)]
    faces = [(c, b, a) for a, b, c in cap]  # bottom faces point -z
    faces += [(a + n, b + n, c + n) for a, b, c in cap]  # top faces point +z
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]  # sides point outward for a CCW outline
    return vertices, np.array(faces)


def main() -> None:
    """Write every mesh."""
    for index in range(6):
        vertices, faces = hull_faces(rock(seed=1000 + index))
        size = vertices.max(axis=0) - vertices.min(axis=0)
        write_obj(
            MESH_DIR / f"rock_{index}.obj",
            vertices,
            faces,
            f"rock_{index}: convex, {size[0]:.2f} x {size[1]:.2f} x {size[2]:.2f} m",
        )
    shapes = {
        "pillar_hex": (extrusion(regular_polygon(6, 0.17), 0.5), "hexagonal pillar"),
        "prism_tri": (
            extrusion(regular_polygon(3, 0.4 / np.sqrt(3), np.pi / 2), 0.4),
            "triangular prism",
        ),
        "wedge": (
            np.array(
                [
                    [-0.2, -0.15, 0.0],
                    [0.2, -0.15, 0.0],
                    [0.2, 0.15, 0.0],
                    [-0.2, 0.15, 0.0],
                    [-0.2, 0.15, 0.35],
                    [0.2, 0.15, 0.35],
                ]
            ),
            "wedge",
        ),
        "crate": (
            np.vstack(
                [
                    extrusion(bevelled_square(0.2, 0.03), 0.37),
                    extrusion(bevelled_square(0.17, 0.03), 0.03) + [0.0, 0.0, 0.37],
                ]
            ),
            "bevelled crate",
        ),
    }
    for name, (points, comment) in shapes.items():
        vertices, faces = hull_faces(points)
        write_obj(MESH_DIR / f"{name}.obj", vertices, faces, f"{name}: convex {comment}")
    vertices, faces = nonconvex_l()
    write_obj(
        TEST_DATA_DIR / "nonconvex_L.obj",
        vertices,
        faces,
        "nonconvex_L: deliberately NOT convex, for the arena checker tests",
    )


if __name__ == "__main__":
    main()
