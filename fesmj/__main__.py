"""``python -m fesmj ...``: the same command line as ``fesmj ...`` (:mod:`fesmj.cli`)."""

import sys

from fesmj.cli import main

sys.exit(main())
