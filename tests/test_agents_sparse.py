"""The first layer as an embedding bag equals the dense layer, forward and backward."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from agents.sparse import SparseInputLinear
from wildfire import BatchedWildfire, load_scenario


def test_sparse_first_layer_equals_dense():
    torch.manual_seed(0)
    cfg = load_scenario("scenario1", setting="mmdp")
    sim = BatchedWildfire(cfg, 16, seed=0, autoreset=True)
    for _ in range(7):
        sim.step(np.random.default_rng(1).integers(0, 5, (16, 2)))
    x = torch.from_numpy(sim.obs.reshape(32, -1).copy())
    dense = nn.Linear(cfg.obs_size, 32)
    sparse = SparseInputLinear(cfg.obs_size, 32)
    sparse.load_state_dict(dense.state_dict())
    g = torch.randn(32, 32)
    yd, ys = dense(x), sparse(x)
    torch.testing.assert_close(ys, yd, rtol=1e-5, atol=1e-5)
    (yd * g).sum().backward()
    (ys * g).sum().backward()
    torch.testing.assert_close(sparse.weight.grad, dense.weight.grad, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(sparse.bias.grad, dense.bias.grad)
