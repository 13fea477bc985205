"""How results show in a terminal and a notebook: one line (``repr``) and a table
(``_repr_html_``), both built from the rows a result names for itself."""

from __future__ import annotations

from html import escape
from typing import Protocol


class Displayed(Protocol):
    def _display(self) -> tuple[str, list[tuple[str, str]]]:
        """A title and (name, value-with-unit) rows, the most telling first."""
        ...


LINE_ROWS = 4
"""How many rows the one-line ``repr`` shows."""


def one_line(result: Displayed) -> str:
    """``<Title: name value, …>`` from the first :data:`LINE_ROWS` rows."""
    title, rows = result._display()
    shown = ", ".join(f"{k} {v}" for k, v in rows[:LINE_ROWS])
    return f"<{title}: {shown}>" if shown else f"<{title}>"


def html_table(result: Displayed) -> str:
    """An HTML table of all rows, with the title as caption (user strings escaped)."""
    title, rows = result._display()
    return table(title, rows)


def table(title: str, rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th style='text-align:left'>{escape(str(k))}</th>"
                   f"<td>{escape(str(v))}</td></tr>" for k, v in rows)
    return f"<table><caption>{escape(title)}</caption>{body}</table>"


def kn(force_N: float) -> str:
    """A force in kN for display."""
    return f"{force_N / 1e3:.6g} kN"
