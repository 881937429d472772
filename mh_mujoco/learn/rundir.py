"""Run-dir files that survive a kill: atomic writes (tmp file, fsync, os.replace), checkpoints
loaded with `torch.load(weights_only=True)`, and the metrics.csv checks `--resume` relies on."""

from __future__ import annotations

import csv
import zipfile
from pathlib import Path

import torch

from mh_mujoco.errors import UserError
from mh_mujoco.files import (  # noqa: F401 (atomic_write_text, one_line: re-exported)
    TMP_MARK,
    atomic_write,
    atomic_write_text,
    one_line,
)

CHECKPOINT_FORMAT = 1
CHECKPOINTS_KEPT = 2


# -- files ------------------------------------------------------------------------------------
def stray_temp_files(run_dir: Path) -> list[Path]:
    """Temp files a killed writer left in a run dir (or its checkpoints/)."""
    found: list[Path] = []
    for directory in (run_dir, run_dir / "checkpoints"):
        if directory.is_dir():
            found += [p for p in directory.glob(f".*{TMP_MARK}*") if p.is_file()]
    return sorted(found)


def save_checkpoint(directory: Path, episodes: int, state: dict) -> Path:
    """Write `ckpt_<episodes>.pt` atomically; keep the newest CHECKPOINTS_KEPT."""
    path = directory / f"ckpt_{episodes:09d}.pt"
    atomic_write(path, lambda handle: torch.save(state, handle))
    for old in sorted(directory.glob("ckpt_*.pt"))[:-CHECKPOINTS_KEPT]:
        old.unlink()
    return path


def latest_checkpoint(directory: Path) -> Path | None:
    """The newest checkpoint in `directory`, or None."""
    found = sorted(directory.glob("ckpt_*.pt")) if directory.is_dir() else []
    return found[-1] if found else None


def verify_checkpoint_archive(path: Path) -> None:
    """Check every member's CRC-32 before torch reads it: torch's zip reader skips the check, so a
    flipped byte in a weight would otherwise load silently. torch stores members uncompressed;
    a compressed member (a crafted file, or one that would expand) is refused."""
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            if info.compress_type != zipfile.ZIP_STORED:
                raise ValueError(f"member {info.filename!r} is compressed; torch stores members")
            with archive.open(info) as stream:
                while stream.read(1 << 22):  # zipfile checks the CRC at the member's end
                    pass


def load_checkpoint(path: Path) -> dict:
    """Load a checkpoint (weights_only) whose archive passes its CRC checks; UserError when it is
    corrupt, truncated or foreign."""
    try:
        verify_checkpoint_archive(path)
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # zip, pickle, EOF and unpickler errors alike
        raise UserError(
            f"checkpoint {path} is corrupt or truncated, or not a checkpoint "
            f"({one_line(exc)}); delete it to fall back to an earlier checkpoint"
        ) from exc
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise UserError(f"{path} is not an mh_mujoco checkpoint of format {CHECKPOINT_FORMAT}")
    return state


def checked_metrics(path: Path, episodes: int, columns: tuple[str, ...]) -> str:
    """The text of `path` cut to its header and the rows of episodes 1..episodes, each once.

    Rows past `episodes` (written after the last checkpoint by a run that was killed) and a
    torn last line are dropped. Raises UserError, before anything is written, when a row of
    1..episodes is missing.
    """
    rows: dict[int, list[str]] = {}
    if path.is_file():
        try:
            with path.open(newline="") as handle:
                body = list(csv.reader(handle))[1:]
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise UserError(f"cannot resume: {path} is unreadable ({exc})") from exc
        for row in body:
            if len(row) == len(columns) and row[0].isdigit() and 1 <= int(row[0]) <= episodes:
                rows.setdefault(int(row[0]), row)
    missing = episodes - len(rows)
    if missing:
        first = min(set(range(1, episodes + 1)) - set(rows))
        raise UserError(
            f"cannot resume: {path} lacks {missing} of the {episodes} episodes the latest "
            f"checkpoint holds (the first: {first}); restore it or start a new run"
        )
    lines = [",".join(columns)] + [",".join(rows[e]) for e in range(1, episodes + 1)]
    return "\n".join(lines) + "\n"


def truncate_metrics(path: Path, episodes: int, columns: tuple[str, ...]) -> None:
    """Keep the header and the rows of episodes 1..episodes, atomically (after a resume)."""
    atomic_write_text(path, checked_metrics(path, episodes, columns))
