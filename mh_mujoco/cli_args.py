"""Argument types shared by the `mh-mujoco` subcommands (argparse `type=` callables)."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn


def positive_int(text: str) -> int:
    """An integer >= 1, or an argparse error naming what was given."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def seed(text: str) -> int:
    """A seed: an integer >= 0 (numpy's Generators take no negative seeds)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a seed (an integer >= 0), got {text!r}"
        ) from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a seed (an integer >= 0), got {value}")
    return value


def seed_list(text: str) -> tuple[int, ...]:
    """Comma-separated different seeds, e.g. `0,1,2`."""
    parts = [part.strip() for part in text.split(",")]
    values = tuple(seed(part) for part in parts if part)
    if not values or len(values) != len(parts):
        raise argparse.ArgumentTypeError(
            f"expected seeds separated by commas (0,1,2), got {text!r}"
        )
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"expected different seeds, got {text!r}")
    return values


def positive_float(text: str) -> float:
    """A finite number > 0, or an argparse error naming what was given."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def fail(message: str) -> NoReturn:
    """A tool's user error: `message` as one `error: ...` line on stderr (its whitespace
    collapsed), exit status 2."""
    print(f"error: {' '.join(message.split())}", file=sys.stderr)
    raise SystemExit(2)


class OneLineParser(argparse.ArgumentParser):
    """A bad flag is one `error: ...` line and exit status 2 (no usage block)."""

    def error(self, message: str) -> NoReturn:
        fail(f"{message} (see --help)")
