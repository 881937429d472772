"""The paper's Fig. 7 analogue: one episode of each algorithm at steps 0, 10 and 40, one row each.

    python tools/snapshots.py --runs runs/reproduce --task spread_mid --out docs/figures/snapshots_spread_mid.png
    python tools/snapshots.py --bundled --task spread_low_matched --algos maddpg,mhddpg \
        --out docs/figures/strong/snapshots_spread_low_matched.png

For each algorithm it takes the seed-0 run dir `RUNS/TASK/ALGO/s0` (with `--bundled` the shipped
policy `assets/checkpoints/TASK_ALGO`), records one evaluation
episode (`mh-mujoco rollout`, seed 100000: the first episode of the protocol's evaluation),
renders the frames (`mh-mujoco render --frames`) and stacks the strips with a label per row. A
last row shows the scripted heuristic on the same episode. The intermediate files go to a
temporary directory.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import imageio.v3 as iio
import numpy as np
from PIL import Image, ImageDraw

from mh_mujoco.evaluate import EVAL_SEED

ROOT = Path(__file__).resolve().parents[1]


def mh(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "mh_mujoco.cli", *args], check=True, cwd=ROOT)


def labelled(strip: np.ndarray, label: str) -> np.ndarray:
    image = Image.fromarray(strip)
    canvas = Image.new("RGB", (image.width, image.height + 22), "white")
    canvas.paste(image, (0, 22))
    ImageDraw.Draw(canvas).text((6, 4), label, fill="black")
    return np.asarray(canvas)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/reproduce"))
    parser.add_argument("--task", default="spread_mid")
    parser.add_argument("--algos", default="ddpg,maddpg,mhddpg")
    parser.add_argument("--frames", default="0,10,40")
    parser.add_argument(
        "--bundled", action="store_true", help="the shipped policies assets/checkpoints/TASK_ALGO"
    )
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:

        def run_dir(algo: str) -> Path:
            if args.bundled:
                return ROOT / "assets" / "checkpoints" / f"{args.task}_{algo}"
            return args.runs / args.task / algo / "s0"

        sources = [(algo, str(run_dir(algo)), []) for algo in args.algos.split(",")]
        sources.append(("heuristic (scripted)", args.task, ["--policy", "heuristic"]))
        for index, (label, target, extra) in enumerate(sources):
            rollout, png = Path(tmp) / f"{index}.rollout.npz", Path(tmp) / f"{index}.png"
            mh(
                "rollout",
                target,
                *extra,
                "--episodes",
                "1",
                "--seed",
                str(EVAL_SEED),
                "--out",
                str(rollout),
            )
            mh(
                "render",
                str(rollout),
                "--frames",
                args.frames,
                "--width",
                "320",
                "--height",
                "240",
                "--out",
                str(png),
            )
            rows.append(labelled(iio.imread(png)[..., :3], f"{label}: steps {args.frames}"))
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(args.out, np.concatenate(rows, axis=0))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
