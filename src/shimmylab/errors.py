"""Exceptions of shimmylab.

``InputError`` carries a one-line message that names the parameter, the value given and what
is allowed; the command-line interface prints it alone and exits with code 2.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: ``str(err)`` is one line naming parameter, value and allowed range."""

    def __init__(self, parameter: str, value: object, allowed: str) -> None:
        self.parameter = parameter
        self.value = value
        self.allowed = allowed
        super().__init__(f"{parameter} = {value!r}: {allowed}")
