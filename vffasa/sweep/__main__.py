"""``python -m vffasa.sweep``: the ``sweep`` sub-command on its own."""

import sys

from vffasa.sweep.command import main

sys.exit(main())
