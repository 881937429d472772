"""Test helpers for tools/leaderboard.py (not a test module: no test_ prefix): the tool loaded
as a module, a call's exit status, and the one error line a refusal prints."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_tool():
    """tools/leaderboard.py as a fresh module."""
    spec = importlib.util.spec_from_file_location(
        "leaderboard_under_test", ROOT / "tools/leaderboard.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def exit_code(function, argv: list[str]) -> int:
    """`function(argv)`'s return value, or the status it exits with."""
    try:
        return function(argv)
    except SystemExit as exc:
        return int(exc.code)


def one_error_line(capsys) -> str:
    """What a refusal printed: exactly one `error: ...` line on stderr."""
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err
    return err
