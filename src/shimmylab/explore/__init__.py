"""``shimmylab explore``: the shimmy explorer in the browser, a local Dash server.

:func:`serve` starts it; :func:`~shimmylab.explore.app.make_app` builds the app alone (for
tests and embedding).  Nothing here is imported by ``import shimmylab``: Dash loads only
when the explorer starts.
"""

from shimmylab.explore.server import serve

__all__ = ["serve"]
