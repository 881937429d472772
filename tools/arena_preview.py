"""Render a top-down PNG of an arena, optionally with its free-space grid, to look at it.

    MUJOCO_GL=egl python tools/arena_preview.py assets/arenas/high.xml --out /tmp/high.png

With `--grid` the cells where a robot (radius 0.1 m + 0.02 m) does not fit are tinted red,
next to the rendered image, so narrow passages and pockets are easy to spot.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

import imageio.v3 as iio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mh_mujoco.sim.arena import SPAWN_CLEARANCE, load_arena  # noqa: E402
from mh_mujoco.sim.grid import free_space_grid  # noqa: E402
from mh_mujoco.sim.render import SceneRenderer  # noqa: E402


def render_top_down(path: Path, size: int = 640) -> np.ndarray:
    """(size, size, 3) uint8 image straight down on the arena, its playable bounds filling it.

    The renderer's `top` view (as `mh-mujoco render --view top`), so the preview shows what
    videos show, the uncoloured parts of a plain arena included.
    """
    arena = load_arena(path)
    model = mujoco.MjModel.from_xml_path(str(path))
    with SceneRenderer(model, arena.bounds, width=size, height=size, view="top") as renderer:
        return renderer.render(model.qpos0, np.zeros((model.nmocap, 3)))


def grid_image(path: Path, size: int = 640) -> np.ndarray:
    """(size, size, 3) uint8 image of the free-space grid: white free, red blocked."""
    grid = free_space_grid(load_arena(path), SPAWN_CLEARANCE)
    image = np.where(grid.free[::-1, :, None], [255, 255, 255], [200, 60, 60]).astype(np.uint8)
    scale = max(1, size // max(image.shape[:2]))
    return np.kron(image, np.ones((scale, scale, 1), dtype=np.uint8))


def main() -> None:
    """Parse arguments, write the PNG."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arena", type=Path, help="arena MJCF file")
    parser.add_argument("--out", type=Path, required=True, help="output PNG")
    parser.add_argument("--grid", action="store_true", help="add the free-space grid")
    args = parser.parse_args()
    image = render_top_down(args.arena)
    if args.grid:
        cells = grid_image(args.arena, image.shape[0])
        pad = np.full((image.shape[0], 8, 3), 255, dtype=np.uint8)
        height = min(image.shape[0], cells.shape[0])
        image = np.concatenate([image[:height], pad[:height], cells[:height]], axis=1)
    iio.imwrite(args.out, image)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
