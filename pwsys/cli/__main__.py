"""``python -m pwsys.cli`` is the same as the ``pwsys`` command."""

import sys

from . import main

sys.exit(main())
