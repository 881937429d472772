"""The one exception type the command line turns into `error: ...` and exit status 2."""


class UserError(ValueError):
    """A user's mistake (bad flag, unknown name, corrupt file): the message says what is valid."""
