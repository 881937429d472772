"""Finding rollout files under a directory for the viewer, never outside it."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

from mh_mujoco.record import FORMAT, HEADER_MEMBER, SUFFIX
from mh_mujoco.record_checks import MAX_HEADER_BYTES, RolloutRuleError, read_bounded


def is_rollout(path: str | Path) -> bool:
    """Cheap test: a zip whose header member names this format (no arrays read; the header's
    declared size is bounded before it is decompressed)."""
    try:
        with zipfile.ZipFile(path) as zf:
            data = read_bounded(zf, HEADER_MEMBER, MAX_HEADER_BYTES)
            return data is not None and json.loads(data).get("format") == FORMAT
    except (
        OSError,
        ValueError,
        AttributeError,
        RecursionError,
        zipfile.BadZipFile,
        RolloutRuleError,
    ):
        return False


def inside(root: Path, path: str | Path) -> Path | None:
    """`path` resolved (symlinks followed) when it is a regular file inside the resolved
    directory `root`, else None."""
    try:
        resolved = (root / path).resolve(strict=True)
    except (OSError, RuntimeError, ValueError):  # missing, a symlink loop, a NUL byte
        return None
    if not resolved.is_relative_to(root) or not resolved.is_file():
        return None
    return resolved


def find_rollouts(root: str | Path) -> list[Path]:
    """Rollout files (*.npz with a rollout header) under directory `root`, resolved, sorted.

    Only files inside `root` are returned: a symlink (to a file or a directory) that resolves
    outside it is skipped, symlinked directories are not descended into (no loops), and each
    file is listed once however many links lead to it.
    """
    root = Path(root).resolve()
    found = set()
    for candidate in root.rglob("*" + SUFFIX):  # rglob does not follow directory symlinks
        resolved = inside(root, candidate)
        if resolved is not None and is_rollout(resolved):
            found.add(resolved)
    return sorted(found)
