"""``python -m vgt``: the ``vgt`` command line."""

import sys

from .cli import main

sys.exit(main())
