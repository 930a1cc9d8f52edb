"""One switch for the thread pools this project's processes use: torch's and numpy's BLAS.

These networks are small; on 2 cores one thread per process is fastest, and the jobs already run
one process per core (docs/stack.md). numpy's BLAS computes the hidden layers in training and
evaluation (``agents.kernels.blas_layers``, ``agents.inference.mlp``), so its pool is limited beside torch's.
"""

from __future__ import annotations


def limit_threads(n: int = 1) -> None:
    """Limit torch's intra-op threads and numpy's BLAS threads to ``n``."""
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(n)
    threadpool_limits(n, user_api="blas")
