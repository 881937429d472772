"""The one exception type the command line turns into `error: ...` and exit status 2."""

from pathlib import Path


class UserError(ValueError):
    """A user's mistake (bad flag, unknown name, corrupt file): the message says what is valid."""


def display_path(path: str | Path) -> str:
    """A path as a user would type it in a message: relative to the working directory when
    inside it, else as given."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except (OSError, ValueError):
        return str(path)
