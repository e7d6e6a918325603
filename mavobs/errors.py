"""User-facing errors: anything raised as :class:`UserError` is shown by the CLI as one line
(``mavobs: <message>``) with a non-zero exit code, never a traceback."""


class UserError(Exception):
    """A mistake of the user's (bad name, bad file, bad value, unreachable link)."""

    exit_code = 2
