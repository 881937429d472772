"""Finding rollout files under a directory for the viewer, never outside it."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

from mh_mujoco.record import FORMAT, HEADER_MEMBER, SUFFIX


def is_rollout(path: str | Path) -> bool:
    """Cheap test: a zip whose header member names this format (no CRC check, no arrays read)."""
    try:
        with zipfile.ZipFile(path) as zf:
            return json.loads(zf.read(HEADER_MEMBER)).get("format") == FORMAT
    except (OSError, KeyError, ValueError, AttributeError, zipfile.BadZipFile):
        return False


def find_rollouts(root: str | Path) -> list[Path]:
    """Rollout files (*.npz with a rollout header) under directory `root`, resolved, sorted.

    Only files inside `root` are returned: a symlink that resolves outside it is skipped.
    """
    root = Path(root).resolve()
    found = set()
    for candidate in root.rglob("*" + SUFFIX):
        resolved = candidate.resolve()
        if resolved.is_file() and resolved.is_relative_to(root) and is_rollout(resolved):
            found.add(resolved)
    return sorted(found)
