"""``python -m validation.benchmarks [--quick] [--json PATH]``: see :mod:`.runner`."""

import sys

from .runner import main

sys.exit(main())
