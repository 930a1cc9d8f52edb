"""``HyperparamError``, apart from the package so that its checks can raise it without a cycle."""

from __future__ import annotations


class HyperparamError(ValueError):
    """A hyperparameter file, block or override is invalid; the message says which and why."""
