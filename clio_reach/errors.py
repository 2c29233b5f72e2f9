"""User-facing input errors: the CLI prints them as one message and exits with code 2."""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input.  ``field`` names the config key or CLI option, ``value`` what was given,
    ``allowed`` what would be accepted."""

    def __init__(self, field: str, value, allowed: str, hint: str = ""):
        self.field = field
        self.value = value
        self.allowed = allowed
        self.hint = hint
        msg = f"{field}: got {value!r}; allowed: {allowed}"
        if hint:
            msg += f" ({hint})"
        super().__init__(msg)


class OutputError(OSError):
    """Writing an output (a figure, a table, a report) failed: the CLI prints one line naming the
    file and the cause and exits with code 1; what was computed before is kept."""

    def __init__(self, path, exc: BaseException, kept: str = ""):
        self.path = str(path)
        msg = f"writing {self.path} failed: {exc.strerror if isinstance(exc, OSError) and exc.strerror else exc}"
        if kept:
            msg += f"; {kept}"
        super().__init__(msg)

    def __str__(self):
        return self.args[0]


def check_output_file(path, fieldname: str = "-o") -> None:
    """Bad input (exit 2) when an output file's path is an existing folder."""
    import os

    if os.path.isdir(path):
        raise InputError(fieldname, str(path), "a file name, not an existing folder")
