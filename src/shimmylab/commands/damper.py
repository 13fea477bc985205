"""The ``shimmylab damper``command."""
