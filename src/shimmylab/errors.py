"""Exceptions of shimmylab.

``InputError`` carries a one-line message that names the parameter, the value given and what
is allowed; the command-line interface prints it alone and exits with code 2.
``OutputError`` is the same for a result that cannot be written where it was asked to go.

Messages are always one printable line of bounded length: the value is shown by its
``repr`` cut to :data:`MAX_VALUE_CHARS` characters, and control characters in the
parameter name or the explanation are shown escaped, so that no user string can break the
line, restyle the terminal or flood it.
"""

from __future__ import annotations

MAX_VALUE_CHARS = 300
"""Longest shown ``repr`` of a rejected value (longer ones are cut, with their length)."""

_MAX_TEXT_CHARS = 600


def printable(text: str, limit: int = _MAX_TEXT_CHARS) -> str:
    """``text`` as one printable line: control characters escaped, cut to ``limit``."""
    out = []
    for ch in str(text):
        if ch.isprintable() or ch == " ":
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape", "backslashreplace").decode("ascii"))
    line = "".join(out)
    if len(line) > limit:
        line = f"{line[:limit]}… ({len(line)} characters)"
    return line


def shown_value(value: object) -> str:
    """The ``repr`` of a value for a message, one line, cut to :data:`MAX_VALUE_CHARS`."""
    try:
        text = repr(value)
    except Exception:  # a value whose repr fails is still reported
        text = f"<{type(value).__name__}>"
    text = printable(text, limit=10**9)
    if len(text) > MAX_VALUE_CHARS:
        size = len(value) if isinstance(value, str | bytes | list | tuple | dict) else None
        more = f" ({size} characters)" if isinstance(value, str | bytes) else (
            f" ({size} items)" if size is not None else "")
        text = f"{text[:MAX_VALUE_CHARS]}…{more}"
    return text


class InputError(ValueError):
    """Bad user input: ``str(err)`` is one line naming parameter, value and allowed range."""

    exit_code = 2

    def __init__(self, parameter: str, value: object, allowed: str) -> None:
        self.parameter = parameter
        self.value = value
        self.allowed = allowed
        super().__init__(f"{printable(parameter)} = {shown_value(value)}: "
                         f"{printable(allowed)}")


class OutputError(InputError):
    """A result cannot be written at the place asked for (refused, or the write failed).

    Raised before any computation when the place is unsuitable, or after a failed write;
    in both cases nothing partial is left there.  :attr:`reason` is the cause of a failed
    write (e.g. ``"no space left on the device"``), None for a refusal.
    """

    reason: str | None = None

    @classmethod
    def failed_write(cls, parameter: str, value: object, reason: str) -> OutputError:
        """The error of a write that failed for ``reason``: nothing was written there."""
        err = cls(parameter, value, f"cannot write ({reason}); nothing was written there")
        err.reason = reason
        return err
