"""Drive a running explorer over HTTP as its page does: change gear fields, redraw the map.

For scripts and load tests (``benchmarks/explore.py``): each :class:`Session` holds its own
gear, as one browser tab does, and sends the same callback requests the page sends.
Standard library only.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
import urllib.request
from typing import Any


def launch(*args: str) -> tuple[subprocess.Popen[str], str]:
    """Start ``shimmylab explore --no-browser --port 0 ARGS...`` as a child process; the
    process and the address it printed (RuntimeError with its output if it printed none).
    Stop it with SIGINT, as Ctrl-C."""
    proc = subprocess.Popen([sys.executable, "-m", "shimmylab", "explore", "--no-browser",
                             "--port", "0", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    found = re.search(r"(http://[^\s]+/)", line)
    if found is None:
        proc.kill()
        _, err = proc.communicate(timeout=10)
        raise RuntimeError(f"the explorer did not start: {line!r} {err[-2000:]}")
    return proc, found.group(1)


def _key(id_: dict[str, str]) -> str:
    """Dash's text form of a dictionary id (sorted keys, no spaces)."""
    return json.dumps(id_, sort_keys=True, separators=(",", ":"))


class Session:
    """One page's worth of explorer state on the server at ``url``."""

    def __init__(self, url: str, timeout: float = 120.0) -> None:
        self.url = url.rstrip("/") + "/"
        self.timeout = timeout
        deps = self._get("_dash-dependencies")
        self._outputs = {d["output"]: d for d in deps}
        layout = self._get("_dash-layout")
        self.gear = _find(layout, "gear")["data"]
        self.names = [c["id"]["name"] for c in _all(layout)
                      if isinstance(c.get("id"), dict) and c["id"].get("type") == "param"]
        self.fields = {c["id"]["name"]: c["value"] for c in _all(layout)
                       if isinstance(c.get("id"), dict) and c["id"].get("type") == "param"}

    def _get(self, path: str) -> Any:
        with urllib.request.urlopen(self.url + path, timeout=self.timeout) as r:
            return json.loads(r.read())

    def _post(self, body: dict[str, Any]) -> dict[str, Any]:
        req = urllib.request.Request(self.url + "_dash-update-component",
                                     data=json.dumps(body).encode(),
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=self.timeout) as r:
            return json.loads(r.read())  # type: ignore[no-any-return]

    def _output(self, part: str) -> str:
        return next(k for k in self._outputs if part in k)

    def call(self, output: str, outputs: list[dict[str, Any]],
             inputs: list[dict[str, Any]], state: list[dict[str, Any]] | None = None
             ) -> dict[str, Any]:
        """Any callback: ``output`` a part of its output text (as in
        ``/_dash-dependencies``), the ids and values of its outputs, inputs and state."""
        one = outputs[0] if len(outputs) == 1 else outputs  # (a lone output: no list)
        return self._post({"output": self._output(output), "outputs": one,
                           "inputs": inputs, "state": state or [],
                           "changedPropIds": [f"{inputs[0]['id']}.{inputs[0]['property']}"]
                           })["response"]

    def draw_map(self, grid: int = 200, layer: str = "linear") -> tuple[float, dict[str, Any]]:
        """Redraw the map for this session's gear: (seconds, the map's callback answer)."""
        body = {"output": self._output("map.figure"),
                "outputs": [{"id": "map", "property": "figure"},
                            {"id": "map-message", "property": "children"}],
                "inputs": [{"id": "gear", "property": "data", "value": self.gear},
                           {"id": "grid", "property": "value", "value": grid},
                           {"id": "layer", "property": "value", "value": layer},
                           {"id": "nonlinear-version", "property": "data", "value": 0},
                           {"id": "point", "property": "data", "value": None}],
                "changedPropIds": ["gear.data"], "state": []}
        t0 = time.perf_counter()
        out = self._post(body)
        return time.perf_counter() - t0, out["response"]

    def set_fields(self, changes: dict[str, str]) -> dict[str, str]:
        """Type ``changes`` into the gear fields (text with units); the session's gear
        becomes the one the server made of them.  Returns the message of every field."""
        values = {**self.fields, **changes}
        params = [{"id": {"name": n, "type": "param"}, "property": "value", "value": values[n]}
                  for n in self.names]
        body = {"output": self._output("gear.data"),
                "outputs": [{"id": "gear", "property": "data"},
                            [{"id": {"name": n, "type": "error"}, "property": "children"}
                             for n in self.names],
                            [{"id": {"name": n, "type": "param"}, "property": "value"}
                             for n in self.names],
                            {"id": "gear-message", "property": "children"}],
                "inputs": [params, {"id": "reset", "property": "n_clicks", "value": None}],
                "state": [{"id": "gear", "property": "data", "value": self.gear}],
                "changedPropIds": [_key({"name": n, "type": "param"}) + ".value"
                                   for n in changes]}
        res = self._post(body)["response"]
        if "gear" in res:
            self.gear = res["gear"]["data"]
        errors = {n: res.get(_key({"name": n, "type": "error"}), {}).get("children", "")
                  for n in self.names}
        self.fields = values  # (as on the page: a refused text stays in its field)
        return errors


def _all(node: Any) -> list[dict[str, Any]]:
    """Every component's props in a Dash layout (depth first)."""
    out: list[dict[str, Any]] = []
    stack = [node]
    while stack:  # (children pushed in reverse: visited in document order)
        n = stack.pop()
        if isinstance(n, list):
            stack.extend(reversed(n))
        elif isinstance(n, dict) and "props" in n:
            out.append(n["props"])
            stack.append(n["props"].get("children"))
        elif isinstance(n, dict):
            stack.extend(reversed([v for v in n.values() if isinstance(v, dict | list)]))
    return out


def _find(layout: Any, id_: str) -> dict[str, Any]:
    return next(p for p in _all(layout) if p.get("id") == id_)
