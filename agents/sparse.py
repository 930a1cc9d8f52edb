"""Names kept for compatibility: the first layer for one-hot observations lives in
``agents.onehot_linear`` (numba CSR extraction, exact forward and backward).

``SparseInputLinear`` is ``OneHotLinear`` (it used to be an embedding bag over all nonzeros with
a dense weight gradient, exact for any input but no faster than ``nn.Linear``; ``OneHotLinear``
is exact for the game's one-hot observations and raises ``ValueError`` on other 2-D inputs),
``sparsify_first_layer`` is ``onehot_first_layer``, ``OneHotMlpPolicy`` is the same class, so runs
saved with ``agents.sparse.OneHotMlpPolicy`` still load.
"""

from __future__ import annotations

from .onehot_linear import OneHotLinear, OneHotMlpExtractor, OneHotMlpPolicy, onehot_first_layer

SparseInputLinear = OneHotLinear
sparsify_first_layer = onehot_first_layer

__all__ = [
    "OneHotLinear",
    "OneHotMlpExtractor",
    "OneHotMlpPolicy",
    "SparseInputLinear",
    "sparsify_first_layer",
]
