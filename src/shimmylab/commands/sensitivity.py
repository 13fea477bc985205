"""The ``shimmylab sensitivity``command."""
