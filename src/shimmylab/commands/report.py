"""The ``shimmylab report`` command."""
