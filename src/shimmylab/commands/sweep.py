"""The ``shimmylab sweep``command."""
