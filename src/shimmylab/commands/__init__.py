"""Commands of the ``shimmylab`` CLI that live outside :mod:`shimmylab.cli`.

Each module here registers its commands on :data:`shimmylab.cli.app` when imported; the CLI
imports them all at the end of its own definitions.
"""
