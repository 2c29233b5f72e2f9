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
