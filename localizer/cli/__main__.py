"""``python -m localizer.cli``: the ``localizer`` command."""

import sys

from localizer.cli import main

sys.exit(main())
