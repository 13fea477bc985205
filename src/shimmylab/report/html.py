"""The report page: one self-contained ``index.html`` (inline CSS, no scripts, no fonts
or other resources from the network; the images are local files in ``img/``).

Every text is escaped with :func:`html.escape`; `backticks` in paragraphs and captions
become ``<code>``.
"""

from __future__ import annotations

import html
import re
from typing import Any

from shimmylab.report.build import Figure, Section, Table

CSS = """
:root { --ink: #1d2733; --muted: #5b6775; --rule: #d5dbe2; --band: #f3f6f9;
        --accent: #1f5f99; }
* { box-sizing: border-box; }
body { margin: 0; color: var(--ink); background: #fff;
       font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans",
             sans-serif; }
header { background: var(--accent); color: #fff; padding: 1.4rem 2rem 1.1rem; }
header h1 { margin: 0 0 .3rem; font-size: 1.6rem; }
header p { margin: .1rem 0; opacity: .92; }
main { max-width: 1180px; margin: 0 auto; padding: 1rem 2rem 3rem; }
nav.toc { background: var(--band); border: 1px solid var(--rule); border-radius: 6px;
          padding: .6rem 1.2rem; margin: 1rem 0 1.5rem; }
nav.toc h2 { font-size: 1rem; margin: .3rem 0; }
nav.toc ol { margin: .2rem 0 .4rem 1.2rem; padding: 0; columns: 2; }
nav.toc a { color: var(--accent); text-decoration: none; }
section { border-top: 2px solid var(--rule); padding-top: .6rem; margin-top: 2rem; }
h2 { font-size: 1.35rem; margin: .4rem 0 .6rem; }
h2 .time { font-size: .8rem; color: var(--muted); font-weight: normal; margin-left: .6rem; }
p { margin: .5rem 0; max-width: 75rem; }
code { font-family: ui-monospace, "DejaVu Sans Mono", monospace; font-size: .9em;
       background: var(--band); padding: 0 .2em; border-radius: 3px; }
figure { margin: 1.2rem 0; padding: .6rem; border: 1px solid var(--rule);
         border-radius: 6px; background: #fff; }
figure img { display: block; max-width: 100%; height: auto; margin: 0 auto; }
figcaption { font-size: .88rem; color: var(--muted); margin-top: .5rem; }
.table-wrap { overflow-x: auto; margin: 1rem 0; }
table { border-collapse: collapse; font-size: .88rem; min-width: 40%; }
caption { caption-side: top; text-align: left; font-weight: 600; padding: .3rem 0;
          color: var(--ink); }
th, td { border: 1px solid var(--rule); padding: .25rem .55rem; text-align: left;
         vertical-align: top; }
th { background: var(--band); }
tbody tr:nth-child(even) td { background: #fafbfc; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
footer { color: var(--muted); font-size: .85rem; border-top: 1px solid var(--rule);
         margin-top: 3rem; padding-top: .6rem; }
"""

_NUMBER = re.compile(r"^[−+\-]?\d[\d.,]*(e[−+\-]?\d+)?$")


def _text(value: str) -> str:
    """Escaped text with `code` spans."""
    parts = str(value).split("`")
    return "".join(f"<code>{html.escape(p)}</code>" if k % 2 else html.escape(p)
                   for k, p in enumerate(parts))


def _table(t: Table) -> str:
    head = "".join(f"<th scope=\"col\">{html.escape(h)}</th>" for h in t.header)
    body = []
    for row in t.rows:
        cells = "".join(
            f"<td class=\"num\">{html.escape(c)}</td>" if _NUMBER.match(c) else
            f"<td>{html.escape(c)}</td>" for c in row)
        body.append(f"<tr>{cells}</tr>")
    return (f"<div class=\"table-wrap\"><table id=\"{html.escape(t.id)}\">"
            f"<caption>{_text(t.caption)}</caption><thead><tr>{head}</tr></thead>"
            f"<tbody>{''.join(body)}</tbody></table></div>")


def _figure(f: Figure) -> str:
    return (f"<figure><img src=\"{html.escape(f.src)}\" alt=\"{html.escape(f.alt)}\">"
            f"<figcaption>{_text(f.caption)}</figcaption></figure>")


def _section(number: int, s: Section) -> str:
    parts = [f"<section id=\"{html.escape(s.id)}\"><h2>{number}. {html.escape(s.title)}"
             f"<span class=\"time\">{s.seconds:.1f} s</span></h2>"]
    for item in s.items:
        if isinstance(item, Table):
            parts.append(_table(item))
        elif isinstance(item, Figure):
            parts.append(_figure(item))
        else:
            parts.append(f"<p>{_text(item)}</p>")
    parts.append("</section>")
    return "\n".join(parts)


def render(meta: dict[str, Any], sections: list[Section]) -> str:
    """The whole page for the run information ``meta`` (gear, source, model, version,
    date, quick, workers, Fz_rows_N, envelope, seconds) and the sections."""
    title = f"shimmylab report: {meta['gear']} ({meta['model']})"
    toc = "".join(f"<li><a href=\"#{html.escape(s.id)}\">{html.escape(s.title)}</a></li>"
                  for s in sections)
    mode = "quick (coarse grids)" if meta["quick"] else "full resolution"
    forces = ", ".join(f"{f / 1e3:g} kN" for f in meta["Fz_rows_N"])
    env = meta["envelope"]
    body = "\n".join(_section(k, s) for k, s in enumerate(sections, 1))
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>{CSS}</style>
</head>
<body>
<header>
<h1>Nose-gear shimmy report: {html.escape(str(meta['gear']))}</h1>
<p>shimmylab {html.escape(str(meta['version']))} · model {html.escape(str(meta['model']))}
 · gear from {html.escape(str(meta['source']))} · {html.escape(str(meta['date']))}</p>
<p>{html.escape(mode)} · one-parameter diagrams at {html.escape(forces)} · damper envelope
V {env['V_m_s'][0]:g}–{env['V_m_s'][1]:g} m/s, Fz {env['Fz_N'][0] / 1e3:g}–{env['Fz_N'][1] / 1e3:g}
 kN · {meta['workers']} workers · built in {meta['seconds']:.0f} s</p>
</header>
<main>
<nav class="toc" aria-label="contents"><h2>Contents</h2><ol>{toc}</ol></nav>
{body}
<footer>Generated by <code>shimmylab report</code>.  Model: Thota, Krauskopf &amp; Lowenberg,
<i>Nonlinear Dynamics</i> 57 (2009) 455–467.  All values SI inside; tables give their
units in the headers.  This page needs no network: styles are inline and the images are in
<code>img/</code>.</footer>
</main>
</body>
</html>
"""
