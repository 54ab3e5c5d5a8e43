"""Errors the bench reports to its user as one clear line (file, key, reason), never a traceback."""


class UserError(Exception):
    """A problem with the user's input: the `mil` command prints it and exits with code 2."""
