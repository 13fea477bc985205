"""The ``shimmylab`` command line: parse, call the analyses, write results.  No numerics here.

Every command is a module of this package with a function ``command``; :data:`COMMANDS`
lists them all, in the order of ``shimmylab --help``, and is the only place that registers
them on :data:`app`.  Shared options and parsers are in :mod:`shimmylab.cli.options`, and
every command prints through :func:`shimmylab.cli.output.emit`, so that ``--json`` is the
same everywhere: standard JSON, SI values, keys with unit suffixes.

Every command accepts quantities with units ("150 kN", "9 deg"); plain numbers are SI.  Bad
input is reported in one line naming the option, the value and what is allowed, with exit
code 2: the library names the Python parameter (``out``, ``t_end``) and :func:`main` prints
the flag (``--out``, ``--t-end``).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from importlib import import_module
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.errors import InputError

__all__ = ["COMMANDS", "app", "flag_name", "main"]

COMMANDS: tuple[tuple[str, str], ...] = (
    # (command, module of shimmylab.cli defining it as ``command``)
    ("simulate", "simulate"),
    ("stability", "stability"),
    ("stability-map", "stability_map"),
    ("hopf", "hopf"),
    ("continue", "continuation"),
    ("diagram", "diagram"),
    ("stress", "stress"),
    ("stress-map", "stress_map"),
    ("rake", "rake"),
    ("damper", "damper"),
    ("sensitivity", "sensitivity"),
    ("scenario", "scenario"),
    ("sweep", "sweep"),
    ("basin", "basin"),
    ("demo", "demo"),
    ("report", "report"),
    ("explore", "explore"),
    ("paper", "paper"),
    ("models", "models"),
)
"""Every command of the CLI and the module that defines it."""

LIBRARY_NAMES: Mapping[str, str] = {"Fz_rows": "Fz"}
"""Library parameters whose command-line option has another Python name."""

HELP = (
    "Aircraft nose-landing-gear shimmy, for the built-in models and your own: simulation, "
    "linear stability, one- and two-parameter continuation and bifurcation diagrams (Hopf, "
    "fold-of-cycles, torus and grazing curves, region maps), stresses and fatigue, operating "
    "scenarios, design studies (damper, rake angle, sensitivity), parameter sweeps, HTML "
    "reports and the figures of Thota, Krauskopf & Lowenberg (2009).  Quantities take units "
    "(150kN, 9deg); --json prints standard JSON in SI units."
)


class _Interrupted(Exception):
    """Ctrl-C or SIGTERM during a command (typer would turn it into a silent exit 130)."""


def flag_name(parameter: str, command: Any) -> str:
    """The flag of the option of ``command`` (a click command) whose Python name is
    ``parameter`` (``t_end`` → ``--t-end``); also for ``NAME.item`` and ``NAME item``
    (``x0 psi`` → ``--x0 psi``).  Other names are returned as they are."""
    flags = {p.name: p.opts[0] for p in getattr(command, "params", ())
             if getattr(p, "param_type_name", "") == "option" and p.opts}
    head, sep, rest = parameter, "", ""
    for mark in (" ", "."):
        if mark in parameter and parameter not in flags:
            head, sep, rest = parameter.partition(mark)
            break
    head = LIBRARY_NAMES.get(head, head)
    if head in flags:
        return flags[head] + (" " + rest if sep else "")
    return parameter


def _with_flag(err: InputError, command: Any) -> InputError:
    """``err`` naming the flag of its parameter (the one place names become flags)."""
    from shimmylab.errors import printable, shown_value

    flag = flag_name(str(err.parameter), command)
    if flag != err.parameter:
        err.parameter = flag
        err.args = (f"{printable(flag)} = {shown_value(err.value)}: "
                    f"{printable(err.allowed)}",)
    return err


class _Commands(typer.core.TyperGroup):
    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as err:
            raise _Interrupted(*err.args) from None
        except InputError as err:
            name = ctx.invoked_subcommand
            raise _with_flag(err, self.get_command(ctx, name) if name else None) from None


app = typer.Typer(
    cls=_Commands,
    add_completion=True,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help=HELP,
)


def _version(value: bool) -> None:
    if value:
        from shimmylab import __version__

        typer.echo(f"shimmylab {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True,
        help="Print the version of shimmylab and exit.")] = False,
) -> None:
    pass


_ABBREVIATIONS = ("Fig.", "Figs.", "e.g.", "i.e.", "cf.", "vs.", "No.")


def summary(doc: str | None, limit: int = 60) -> str:
    """The first sentence of a command's docstring for the list of commands (an
    abbreviation such as "Fig." ends none), cut at a word before ``limit`` characters."""
    words = " ".join((doc or "").split()).split(" ")
    first: list[str] = []
    for word in words:
        first.append(word)
        if word.endswith(".") and word.lstrip("(") not in _ABBREVIATIONS and len(first) > 1:
            break
    text = " ".join(first)
    if len(text) <= limit:
        return text
    cut = text[:limit - 1].rsplit(" ", 1)[0].rstrip(",;:")
    return cut + "…"


for _name, _module in COMMANDS:
    _command = import_module(f"shimmylab.cli.{_module}").command
    app.command(_name, short_help=summary(_command.__doc__))(_command)


# --------------------------------------------------------------------------- entry point
def _error(text: str) -> None:
    """Print one error line on stderr (control characters escaped, length bounded)."""
    from shimmylab.errors import printable

    typer.echo(printable(text, limit=2000), err=True)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI.  Bad input or an unwritable output → one line on stderr and exit code
    2; Ctrl-C, SIGTERM or SIGHUP → one line and exit code 130 (finished work is kept, no
    temporary file or process is left); an internal error → one line and exit code 70
    (``SHIMMYLAB_DEBUG=1`` shows the traceback)."""
    import os

    from shimmylab._processes import terminate_as_interrupt

    for stream in (sys.stdout, sys.stderr):  # never fail on printing a strange file name
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):
                pass
    try:
        with terminate_as_interrupt():
            result = app(args=argv, standalone_mode=False)
    except InputError as err:
        _error(f"error: {err}")
        return err.exit_code
    except typer.Exit as err:
        return int(err.exit_code)
    except typer.Abort as err:  # click turns Ctrl-C into Abort
        cause = err.__cause__ or err.__context__
        _error(f"interrupted ({cause.args[0]})" if isinstance(cause, KeyboardInterrupt)
               and cause.args else "interrupted")
        return 130
    except (KeyboardInterrupt, _Interrupted) as err:
        _error(f"interrupted ({err.args[0]})" if err.args else "interrupted")
        return 130
    except typer.TyperException as err:  # usage errors of the command-line parser
        message = err.format_message()  # type: ignore[attr-defined]
        if type(err).__name__ == "NoArgsIsHelpError":
            typer.echo(message)
            return 0
        _error("error: " + " ".join(message.split()))
        return 2
    except RecursionError:
        _error("error: input nested too deeply to be read")
        return 2
    except MemoryError:
        _error("error: out of memory (reduce the size of the grid, sweep or time span)")
        return 2
    except Exception as err:
        if os.environ.get("SHIMMYLAB_DEBUG"):
            raise
        where = ""
        tb = err.__traceback__
        while tb is not None:
            frame = tb.tb_frame
            where = f" at {Path(frame.f_code.co_filename).name}:{tb.tb_lineno}"
            tb = tb.tb_next
        _error(f"internal error: {type(err).__name__}: {err}{where} (a bug of shimmylab: "
               "please report it; SHIMMYLAB_DEBUG=1 shows the traceback)")
        return 70
    return result if isinstance(result, int) else 0
