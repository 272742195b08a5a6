"""``python -m vffasa.cli``: the ``vffasa`` command."""

import sys

from vffasa.cli import main

sys.exit(main())
