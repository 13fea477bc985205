"""The ``shimmylab paper`` command."""
