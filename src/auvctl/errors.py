"""Exceptions shared across auvctl."""


class UserError(Exception):
    """A mistake in what the user asked for: the CLI reports it in one line, exit code 2."""
