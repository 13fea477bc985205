"""The ``shimmylab scenario``command."""
