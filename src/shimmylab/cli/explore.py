"""``shimmylab explore``: the interactive shimmy explorer in the browser (a local server)."""

from __future__ import annotations

from typing import Annotated

import typer

from shimmylab.cli.options import GearOpt, JsonOpt, ModelOpt, gear_of, model_of
from shimmylab.cli.output import console


def command(
    gear: GearOpt = None,
    model: ModelOpt = None,
    port: Annotated[int, typer.Option(
        "--port", help="TCP port of the server (0: any free port).")] = 8050,
    host: Annotated[str, typer.Option(
        "--host", help="Address to listen on. Default 127.0.0.1: this machine only; any "
        "other address lets other machines run computations on this one.")] = "127.0.0.1",
    no_browser: Annotated[bool, typer.Option(
        "--no-browser", help="Do not open the browser (print the address only).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Explore a gear in the browser: the (V, Fz) stability map with the Hopf, SL and torus
    curves and the regions; click a point for its eigenmodes, a simulated time series, the
    periodic orbits and the strut stresses with the fatigue damage rate; change any gear
    parameter and watch the map move.  Local and offline: every script is served by this
    machine.  Ctrl-C stops it."""
    from shimmylab.explore.server import check_host, check_port, serve

    check_host(host)
    check_port(port)
    m = model_of(model)
    g = gear_of(gear)
    out = console()

    def warn(text: str) -> None:
        console(stderr=True).print(text, markup=False, highlight=False)

    said: list[str] = []
    json_out = None
    if as_json:  # standard output keeps the JSON alone: anything else written there (by
        import os  # a library, a thread, a worker process) goes to standard error
        import sys

        sys.stdout.flush()
        json_out = os.fdopen(os.dup(1), "w")
        os.dup2(2, 1)

    def say(text: str) -> None:
        first = not said
        said.append(text)  # (first: a Ctrl-C during the print must not make it twice)
        if not as_json:
            out.print(text, markup=False, highlight=False)
        elif first:  # the address, as one JSON object; the stop on stderr
            import re

            from shimmylab._json import dumps

            url = re.search(r"http://\S+", text)
            address = url.group(0) if url else ""
            port_text = address.rstrip("/").rsplit(":", 1)[-1]
            print(dumps({"url": address, "host": host,
                         "port": int(port_text) if port_text.isdigit() else None},
                        indent=None), file=json_out, flush=True)
        else:
            console(stderr=True).print(text, markup=False, highlight=False)

    serve(m, g, host=host, port=port, open_browser=not no_browser, say=say, warn=warn)
