"""Files that a kill can never leave half-written: write to a temp file beside the target, fsync,
then os.replace (and fsync the directory). Used by run dirs, rollout files and exported pages."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from mh_mujoco.errors import UserError

TMP_MARK = ".tmp"
"""Temp files are named `.<name>.tmp<pid>`, so a killed writer's leftovers are easy to find."""


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _tmp_path(path: Path) -> Path:
    return path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}")


def one_line(exc: BaseException, limit: int = 300) -> str:
    """`Type: message` on one line (torch's messages span several), at most `limit` chars."""
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def atomic_write(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """Write via `write(file)` to a tmp file beside `path`, fsync, then os.replace.

    Raises UserError when the disk refuses (full, read-only, gone); `path` is then untouched.
    """
    path = Path(path)
    tmp = _tmp_path(path)
    try:
        with tmp.open("wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror or exc}; {path} is unchanged") from exc
    except RuntimeError as exc:  # torch.save reports a failed write as a RuntimeError
        raise UserError(f"cannot write {path}: {one_line(exc)}; {path} is unchanged") from exc
    finally:
        tmp.unlink(missing_ok=True)
    _fsync_dir(path.parent)


def atomic_write_text(path: Path, text: str) -> None:
    """Replace `path` by `text` atomically (a kill leaves the old or the new file)."""
    atomic_write(path, lambda handle: handle.write(text.encode()))
