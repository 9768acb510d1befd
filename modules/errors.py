"""The project's one exception for bad user input (pure; importable everywhere)."""


class UserError(ValueError):
    """Bad input from the user — an option, a scene spec or template, a run folder or file.

    The CLI prints its message as one line and exits with status 2; it names the field,
    the value and what is allowed. Every other exception is a bug and keeps its
    traceback. A ``ValueError`` subclass, so library callers may catch either.
    """
