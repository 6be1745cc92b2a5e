"""``python -m minesim``: the same as the ``minesim`` command."""

import sys

from minesim.app.cli import main

sys.exit(main())
