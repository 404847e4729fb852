"""``python -m validation [OUT_DIR] [--case NAME ...] [--list]``: see :mod:`validation.suite`."""

import sys

from .suite import main

sys.exit(main())
