"""``python -m shimmylab``: the command line (:func:`shimmylab.cli.main`)."""

import sys

from shimmylab.cli import main

sys.exit(main())
