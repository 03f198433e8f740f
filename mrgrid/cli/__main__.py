"""``python -m mrgrid.cli``: the same as the ``mrgrid`` command."""

import sys

from mrgrid.cli.main import main

sys.exit(main())
