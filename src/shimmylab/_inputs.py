"""Reading the user's input files safely: regular files only, of bounded size and nesting.

Gear files, sweep definitions and scenario tables are read through :func:`read_text` and
:func:`read_toml`.  A path that is a folder, a device (``/dev/zero``), a named pipe or a
socket is refused without being read or blocking, also behind a symbolic link; a file
larger than the limit is refused after reading at most one byte more than the limit; a
UTF-8 byte-order mark is dropped; TOML nested deeper than :data:`MAX_DEPTH` is refused.
Every refusal is an :class:`~shimmylab.errors.InputError` naming the file.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from shimmylab.errors import InputError

__all__ = ["MAX_BYTES", "MAX_DEPTH", "read_bytes", "read_text", "read_toml", "regular_file"]

MAX_BYTES = 4 << 20
"""Largest input file read (4 MiB): far above any gear file, sweep or scenario table."""

MAX_DEPTH = 16
"""Deepest nesting of tables and arrays in a TOML input (gear files need 3)."""

_BOM = "\ufeff"


def _why(err: OSError) -> str:
    return err.strerror or type(err).__name__


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def regular_file(path: str | os.PathLike[str], parameter: str, what: str) -> Path:
    """``path`` if it names an existing regular file (symbolic links followed).

    Raises
    ------
    InputError
        If it does not exist, cannot be examined, or is a folder, device, pipe or socket.
    """
    shown = os.fspath(path)
    if not str(shown).strip() or "\0" in str(shown):
        raise InputError(parameter, str(shown), f"the name of {what}")
    try:
        mode = os.stat(shown).st_mode
    except FileNotFoundError:
        raise InputError(parameter, str(shown), "no such file") from None
    except (OSError, ValueError) as err:
        why = _why(err) if isinstance(err, OSError) else str(err)
        raise InputError(parameter, str(shown), f"{what} (cannot read it: {why})") from None
    if not stat.S_ISREG(mode):
        raise InputError(parameter, str(shown), f"{what}; this is {_kind(mode)}")
    return Path(shown)


def read_bytes(path: str | os.PathLike[str], parameter: str, what: str,
               max_bytes: int = MAX_BYTES) -> bytes:
    """The content of a regular file of at most ``max_bytes`` bytes.

    The file is opened without blocking and checked again after opening, so a pipe or
    device swapped in meanwhile is refused too; at most ``max_bytes + 1`` bytes are read.
    """
    regular_file(path, parameter, what)
    shown = os.fspath(path)
    try:
        fd = os.open(shown, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as err:
        raise InputError(parameter, str(shown), f"{what} (cannot open it: {_why(err)})"
                         ) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise InputError(parameter, str(shown), f"{what}; this is {_kind(mode)}")
        chunks = []
        size = 0
        while size <= max_bytes:
            block = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not block:
                break
            chunks.append(block)
            size += len(block)
    except OSError as err:
        raise InputError(parameter, str(shown), f"{what} (cannot read it: {_why(err)})"
                         ) from None
    finally:
        os.close(fd)
    if size > max_bytes:
        raise InputError(parameter, str(shown), f"{what} of at most {max_bytes >> 20} MiB "
                         "(input size limit)")
    return b"".join(chunks)


def read_text(path: str | os.PathLike[str], parameter: str, what: str,
              max_bytes: int = MAX_BYTES) -> str:
    """The UTF-8 text of a regular file (a leading byte-order mark dropped)."""
    raw = read_bytes(path, parameter, what, max_bytes)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(parameter, os.fspath(path), f"{what} in UTF-8 text (byte "
                         f"{err.start} is not UTF-8: is it a binary file?)") from None
    if "\0" in text:
        raise InputError(parameter, os.fspath(path), f"{what} in text (it holds NUL bytes: "
                         "is it a binary file?)")
    return text[1:] if text.startswith(_BOM) else text


def depth(value: Any) -> int:
    """Nesting depth of tables and arrays (a scalar is 0), without recursion."""
    deepest = 0
    stack = [(value, 0)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, dict):
            children = list(item.values())
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, level + 1)
        if level + 1 > MAX_DEPTH:
            return level + 1
        stack.extend((child, level + 1) for child in children)
    return deepest


def parse_toml(text: str, parameter: str, source: str, what: str) -> dict[str, Any]:
    """Parse TOML text with bounded nesting; errors name ``source``."""
    if text.startswith(_BOM):
        text = text[1:]
    try:
        content = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(parameter, source, f"invalid TOML: {exc}") from None
    except RecursionError:
        raise InputError(parameter, source, f"{what} nested at most {MAX_DEPTH} levels deep"
                         ) from None
    if depth(content) > MAX_DEPTH:
        raise InputError(parameter, source, f"{what} nested at most {MAX_DEPTH} levels deep")
    return content


def read_toml(path: str | os.PathLike[str], parameter: str, what: str,
              max_bytes: int = MAX_BYTES) -> dict[str, Any]:
    """Read a TOML file (see :func:`read_text` and :func:`parse_toml`)."""
    return parse_toml(read_text(path, parameter, what, max_bytes), parameter,
                      os.fspath(path), what)
