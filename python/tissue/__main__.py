"""``python -m tissue``: the same command line as ``tissue`` (see :mod:`tissue.cli`)."""

import sys

from .cli import main

sys.exit(main())
