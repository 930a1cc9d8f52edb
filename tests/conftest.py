"""Shared test set-up.

Helpers that several test modules use (observation samples, tolerances, tiny policies, fake run
folders, short training runs) live in ``tests/helpers.py`` as plain functions and constants; a
test imports them with ``from helpers import ...``. No test module imports from another test
module. This file puts ``tests/`` on ``sys.path`` so that import works whatever pytest's
``--import-mode`` (the default ``prepend`` mode would add it anyway; ``importlib`` would not).
"""

from __future__ import annotations

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
