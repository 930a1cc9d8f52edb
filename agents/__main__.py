"""``python -m agents`` is ``python -m agents.train``."""

import sys

from .train import main

sys.exit(main())
