"""The one exception type for bad input (style.md: a message that names the field and the range)."""


class InputError(ValueError):
    """Bad user input: a file, a config field or a command-line value.

    The message is one line that names the offending field and what is allowed; the CLI prints it
    as ``crankcrack: error: <message>`` and exits with status 2.
    """


class SolverError(RuntimeError):
    """A solver that cannot finish (e.g. Zeno-like crack chatter): one line, exit status 1."""
