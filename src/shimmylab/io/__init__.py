"""Reading and writing of shimmylab files."""
