"""Seeded byte flips and truncations of a good rollout file and a good checkpoint: each damaged
copy must be refused with one line (a UserError) or read back the same data, never raise
anything else or hang. Prints one JSON object of counts (the reliability figures of
docs/BENCHMARKS.md); tests/test_rollout_hostile.py runs the same cases at a CI size.

    python tools/fuzz_files.py --cases 1000 --seed 20261220 --json
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import signal
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

HANG_SECONDS = 60


def mutations(data: bytes, rng: np.random.Generator, cases: int):
    """`cases` damaged copies of `data`: three in four flip 1-8 random bytes anywhere, one in
    four is a truncation at a random length."""
    for case in range(cases):
        if case % 4 == 3:
            yield data[: int(rng.integers(0, len(data)))]
        else:
            out = bytearray(data)
            for where in rng.integers(0, len(data), size=int(rng.integers(1, 9))):
                out[where] ^= int(rng.integers(1, 256))
            yield bytes(out)


def same_data(a, b) -> bool:
    """Equal nested dicts/lists of tensors, arrays and primitives (NaN equal to NaN)."""
    import torch

    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_data(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(same_data(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, torch.Tensor):
        return a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    return a == b or (a != a and b != b)


class Hang(Exception):
    """A read that outlived HANG_SECONDS."""


def _alarm(signum, frame):
    raise Hang()


def fuzz(data: bytes, suffix: str, read, cases: int, seed: int, workdir: Path) -> dict:
    """Counts of the damaged copies `read(path)` refused (UserError with one line) and read
    back equal to `read` of the original; any other outcome is listed in "failures"."""
    from mh_mujoco.errors import UserError

    original = workdir / f"original{suffix}"
    original.write_bytes(data)
    reference = read(original)
    counts = {"tried": 0, "refused": 0, "same": 0, "failures": []}
    previous = signal.signal(signal.SIGALRM, _alarm)
    try:
        for case, damaged in enumerate(mutations(data, np.random.default_rng(seed), cases)):
            path = workdir / f"case{case}{suffix}"
            path.write_bytes(damaged)
            counts["tried"] += 1
            signal.alarm(HANG_SECONDS)  # a hang guard, not a timing figure
            try:
                result = read(path)
            except UserError as exc:
                if "\n" in str(exc).strip():
                    counts["failures"].append(f"case {case}: a refusal of several lines")
                else:
                    counts["refused"] += 1
                continue
            except Exception as exc:  # what must never happen: reported, not raised
                counts["failures"].append(f"case {case}: {type(exc).__name__}: {exc}")
                continue
            finally:
                signal.alarm(0)
                path.unlink()
            if same_data(result, reference):
                counts["same"] += 1
            else:
                counts["failures"].append(f"case {case}: read back different data")
    finally:
        signal.signal(signal.SIGALRM, previous)
    return counts


def read_rollout_data(path: Path) -> dict:
    """Everything a rollout holds, compiled scene checked, as plain data."""
    from mh_mujoco.record import read_rollout

    rollout = read_rollout(path)
    rollout.load_model()
    return {
        "header": rollout.header,
        "arrays": rollout.arrays,
        "scene": rollout.scene_xml,
        "assets": rollout.assets,
    }


def read_checkpoint_data(path: Path) -> dict:
    from mh_mujoco.learn.rundir import load_checkpoint

    return load_checkpoint(path)


def good_files(workdir: Path) -> tuple[Path, Path]:
    """A 2-episode heuristic rollout of spread_mid and the checkpoint of an 8-episode run."""
    from mh_mujoco.cli import main

    rollout = workdir / "good.rollout.npz"
    argv = ["rollout", "spread_mid", "--policy", "heuristic", "--episodes", "2"]
    if main([*argv, "--out", str(rollout)]) != 0:
        raise SystemExit("could not record the good rollout")
    run = workdir / "run"
    argv = ["train", "spread_low", "--algo", "maddpg", "--episodes", "8", "--num-envs", "8"]
    if main([*argv, "--out", str(run), "--no-progress"]) != 0:
        raise SystemExit("could not train the good checkpoint")
    return rollout, sorted((run / "checkpoints").glob("ckpt_*.pt"))[-1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000, help="damaged copies of each file")
    parser.add_argument("--seed", type=int, default=20261220, help="seed of the damage")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.cases < 1 or args.seed < 0:
        print("error: --cases must be >= 1 and --seed >= 0", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        with contextlib.redirect_stdout(io.StringIO()):  # the commands' own lines
            rollout, checkpoint = good_files(workdir)
        report = {
            "cases": args.cases,
            "seed": args.seed,
            "rollout": fuzz(
                rollout.read_bytes(),
                ".rollout.npz",
                read_rollout_data,
                args.cases,
                args.seed,
                workdir,
            ),
            "checkpoint": fuzz(
                checkpoint.read_bytes(), ".pt", read_checkpoint_data, args.cases, args.seed, workdir
            ),
        }
    if args.json:
        print(json.dumps(report))
    else:
        for kind in ("rollout", "checkpoint"):
            c = report[kind]
            print(
                f"{kind}: {c['tried']} damaged copies, {c['refused']} refused with one line, "
                f"{c['same']} read back the same, {len(c['failures'])} failures"
            )
            for failure in c["failures"]:
                print(f"  {failure}")
    failed = report["rollout"]["failures"] or report["checkpoint"]["failures"]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
