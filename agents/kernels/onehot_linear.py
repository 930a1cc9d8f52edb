"""The paper network's first layer, exact and fast for the game's one-hot observation.

The observation of ``D = C * P + 1`` floats is one-hot (``wildfire.layout``): ``P = (n+1)^2``
cells, planes 0..3 healthy / on fire / burnt / wall with exactly one of them set per cell,
planes 4..C-1 one cell per other agent, and last ``t / horizon``. With ``W0`` the healthy
plane's columns, for such an ``x``

    W x + b = (b + sum_c W0[:, c]) + sum_{(ch >= 1, c) set} (W_ch[:, c] - [ch <= 3] W0[:, c]) + t w_t

so a row costs one weight row per wall cell, burning or burnt tree and other agent (about 50 to
200 of them) instead of 1281 products. ``OneHotLinear`` is an ``nn.Linear`` (same parameters,
layout, initialisation, state dict) computed that way with numba kernels, forward and backward:

- the input arrives as its CSR (``agents.kernels.csr``): per row the set entries of planes
  1..C-1 and the time; an input that is not such an observation raises ``ValueError``.
- forward: ``out = base + sum of delta-table rows + t * w_t``, the delta table ``((C-1) P, H)``
  (``W_ch - W0`` for the tree/wall planes, ``W_ch`` for agent planes) rebuilt from the current
  weight at every call (a transposed copy, cheap next to the layer).
- backward: the exact weight and bias gradients: the output gradients summed into the
  delta-table gradient (per table row over the batch rows holding it: the CSR's transpose,
  computed once for both nets), mapped back (agent and tree/wall columns are their delta rows; a healthy
  column is the total output gradient minus its cell's three tree/wall rows; the time column is
  ``g^T t``; the bias ``sum g``). The input gradient, only when asked for, is the dense ``g W``.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from numba import njit
from torch import nn

from wildfire.layout import infer_layout

from .blas_layers import BlasLinear, relink_linear
from .csr import CSR, extract_csr
from .row_sums import add_rows

__all__ = ["OneHotLinear", "onehot_first_layer", "gather_tables", "rows_backward", "rows_forward"]


@njit(cache=True, nogil=True)
def _add_cross(src, s0, dst, d0, side):  # pragma: no cover - compiled
    """``dst[d0 + r side + c] += sum of src rows over row r and column c of the side x side grid at
    s0, each cell once`` (row sum + column sum - the cell): the wall-cross map, which is symmetric,
    so the same call serves the forward tables and the backward gradient."""
    hidden = src.shape[1]
    row_sum = np.zeros((side, hidden), dtype=np.float32)
    col_sum = np.zeros((side, hidden), dtype=np.float32)
    for r in range(side):
        for c in range(side):
            x = src[s0 + r * side + c]
            rs = row_sum[r]
            cs = col_sum[c]
            for h in range(hidden):
                rs[h] += x[h]
                cs[h] += x[h]
    for r in range(side):
        for c in range(side):
            x = src[s0 + r * side + c]
            o = dst[d0 + r * side + c]
            rs = row_sum[r]
            cs = col_sum[c]
            for h in range(hidden):
                o[h] += rs[h] + cs[h] - x[h]


@njit(cache=True, nogil=True)
def _tables_kernel(w, bias, n_planes, plane, side, delta, base):  # pragma: no cover - compiled
    """The gather tables from the weight ``(H, C P + 1)``: row ``(ch - 1) P + c`` of ``delta`` is
    ``W_ch[:, c] - W0[:, c]`` for ch 1..3 and ``W_ch[:, c]`` for agent planes; row
    ``(C - 1) P + r0 side + c0`` is the wall cross through (r0, c0): the wall rows of row r0 and
    column c0 summed, each cell once. ``base = bias + sum_c W0[:, c]``."""
    hidden = w.shape[0]
    blk = 16
    for h0 in range(0, hidden, blk):  # blocked transpose
        h1 = min(h0 + blk, hidden)
        for ch in range(1, n_planes):
            off = ch * plane
            dst = (ch - 1) * plane
            for c in range(plane):
                d = delta[dst + c]
                if ch <= 3:
                    for h in range(h0, h1):
                        d[h] = w[h, off + c] - w[h, c]
                else:
                    for h in range(h0, h1):
                        d[h] = w[h, off + c]
    for h in range(hidden):
        s = np.float32(0.0)
        for c in range(plane):
            s += w[h, c]
        base[h] = bias[h] + s
    cross = (n_planes - 1) * plane
    delta[cross : cross + plane] = 0.0
    _add_cross(delta, 2 * plane, delta, cross, side)


@njit(cache=True, nogil=True)
def _gather_kernel(indptr, idx, t, delta, base, w_time, out):  # pragma: no cover - compiled
    """``out[b] = base + t[b] w_time + sum_k delta[idx[k]]`` over row b's entries."""
    n_rows, hidden = out.shape
    acc = np.empty(hidden, dtype=np.float32)
    for b in range(n_rows):
        tb = t[b]
        for h in range(hidden):
            acc[h] = base[h] + tb * w_time[h]
        add_rows(acc, delta, idx, indptr[b], indptr[b + 1])
        o = out[b]
        for h in range(hidden):
            o[h] = acc[h]


@njit(cache=True, nogil=True)
def _scatter_kernel(colptr, rows, t, grad, gdelta, gsum, gtime):  # pragma: no cover - compiled
    """``gdelta[j] = sum of grad[b]`` over the batch rows b that hold entry j (the CSC of the
    batch: each table row summed in registers and written once), ``gsum = sum_b grad[b]``,
    ``gtime = sum_b t[b] grad[b]``."""
    n_rows, hidden = grad.shape
    for h in range(hidden):
        gsum[h] = 0.0
        gtime[h] = 0.0
    for b in range(n_rows):
        g = grad[b]
        tb = t[b]
        for h in range(hidden):
            gsum[h] += g[h]
            gtime[h] += tb * g[h]
    acc = np.empty(hidden, dtype=np.float32)
    for j in range(colptr.shape[0] - 1):
        for h in range(hidden):
            acc[h] = 0.0
        add_rows(acc, grad, rows, colptr[j], colptr[j + 1])
        d = gdelta[j]
        for h in range(hidden):
            d[h] = acc[h]


@njit(cache=True, nogil=True)
def _grad_weight_kernel(gdelta, gsum, gtime, n_planes, plane, side, grad_w):  # pragma: no cover - compiled
    """The weight gradient ``(H, C P + 1)`` from the table gradient: a cross row's gradient goes to
    every wall cell of its row and column; column ``ch P + c`` (ch >= 1) is table row
    ``(ch - 1) P + c``; a healthy column is ``gsum`` minus its cell's three tree/wall rows (the
    base holds every healthy column once per row); the time column is ``gtime``."""
    hidden = gdelta.shape[1]
    wall = 2 * plane
    cross = (n_planes - 1) * plane
    _add_cross(gdelta, cross, gdelta, wall, side)  # the cross map is symmetric: its own adjoint
    blk = 16
    for h0 in range(0, hidden, blk):  # blocked transpose
        h1 = min(h0 + blk, hidden)
        for c in range(plane):
            g1 = gdelta[c]
            g2 = gdelta[plane + c]
            g3 = gdelta[wall + c]
            for h in range(h0, h1):
                grad_w[h, c] = gsum[h] - (g1[h] + g2[h] + g3[h])
        for ch in range(1, n_planes):
            off = ch * plane
            src = (ch - 1) * plane
            for c in range(plane):
                d = gdelta[src + c]
                for h in range(h0, h1):
                    grad_w[h, off + c] = d[h]
    last = n_planes * plane
    for h in range(hidden):
        grad_w[h, last] = gtime[h]


# ---- the layer ----------------------------------------------------------------------------------
def gather_tables(weight: torch.Tensor, bias: torch.Tensor | None, n_planes: int, plane: int):
    """``(delta (C P, H), base (H,), w_time (H,))`` as contiguous float32 numpy arrays (see
    ``_tables_kernel``), from the current parameters."""
    w = weight.detach().contiguous().numpy()
    hidden = w.shape[0]
    delta = np.empty((n_planes * plane, hidden), dtype=np.float32)
    base = np.empty(hidden, dtype=np.float32)
    b = bias.detach().contiguous().numpy() if bias is not None else np.zeros(hidden, dtype=np.float32)
    _tables_kernel(w, b, n_planes, plane, math.isqrt(plane), delta, base)
    return delta, base, np.ascontiguousarray(w[:, -1])


def rows_forward(weight: torch.Tensor, bias: torch.Tensor | None, csr: CSR, tables=None) -> np.ndarray:
    """``x W^T + b`` for the rows of ``csr`` as a sum of weight rows, ``(B, H)`` float32 (``tables``:
    ``gather_tables`` of these parameters when already built)."""
    delta, base, w_time = tables or gather_tables(weight, bias, csr.n_planes, csr.plane)
    out = np.empty((csr.t.shape[0], weight.shape[0]), dtype=np.float32)
    _gather_kernel(csr.indptr, csr.idx, csr.t, delta, base, w_time, out)
    return out


def rows_backward(grad_out: np.ndarray, csr: CSR, grad_w: np.ndarray, grad_b: np.ndarray) -> None:
    """The exact weight ``(H, C P + 1)`` and bias ``(H,)`` gradients of ``rows_forward`` for the
    output gradient ``grad_out (B, H)``, written into ``grad_w`` and ``grad_b``."""
    c, p = csr.n_planes, csr.plane
    hidden = grad_out.shape[1]
    gdelta = np.empty((c * p, hidden), dtype=np.float32)
    gtime = np.empty(hidden, dtype=np.float32)
    _scatter_kernel(*csr.csc(), csr.t, grad_out, gdelta, grad_b, gtime)
    _grad_weight_kernel(gdelta, grad_b, gtime, c, p, math.isqrt(p), grad_w)


class _OneHotLinearFn(torch.autograd.Function):
    """``(x, weight, bias, csr) -> x W^T + b`` with ``x`` given by its CSR (``x`` itself is only
    used for the input gradient, the dense ``g W``, when asked for)."""

    @staticmethod
    def forward(ctx, x, weight, bias, csr: CSR, tables=None):
        out = rows_forward(weight, bias, csr, tables)
        ctx.csr = csr
        ctx.has_bias = bias is not None
        ctx.save_for_backward(weight if ctx.needs_input_grad[0] else None)
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx, grad_out):
        (weight,) = ctx.saved_tensors
        grad_x = grad_w = grad_b = None
        if ctx.needs_input_grad[0]:
            grad_x = grad_out @ weight
        if ctx.needs_input_grad[1] or ctx.needs_input_grad[2]:
            grad_w, grad_b = _OneHotGradFn.apply(grad_out, ctx.csr)
            if not ctx.needs_input_grad[1]:
                grad_w = None
            if not (ctx.has_bias and ctx.needs_input_grad[2]):
                grad_b = None
        return grad_x, grad_w, grad_b, None, None


class _OneHotGradFn(torch.autograd.Function):
    """``(g, csr) -> (g^T x, sum g)``: the weight and bias gradients, as a differentiable function
    of the output gradient (its own backward is the layer's forward with the incoming weight and
    bias gradients as parameters), so double backward (TRPO's Fisher products) is exact too."""

    @staticmethod
    def forward(ctx, grad_out, csr: CSR):
        c, p = csr.n_planes, csr.plane
        g = grad_out.detach().float().contiguous().numpy()
        hidden = g.shape[1]
        gw = np.empty((hidden, c * p + 1), dtype=np.float32)
        gsum = np.empty(hidden, dtype=np.float32)
        rows_backward(g, csr, gw, gsum)
        ctx.csr = csr
        ctx.shape = (hidden, c * p + 1)
        return torch.from_numpy(gw), torch.from_numpy(gsum)

    @staticmethod
    def backward(ctx, v_w, v_b):
        if v_w is None:
            v_w = torch.zeros(ctx.shape)
        return _OneHotLinearFn.apply(None, v_w.float().contiguous(), v_b, ctx.csr), None


class OneHotLinear(BlasLinear):
    """``nn.Linear`` computed for the game's one-hot observations as a sum of weight rows (exact).

    ``forward(x)`` extracts the CSR itself; ``forward_csr(x, csr)`` reuses one (e.g. shared by the
    policy and value nets). A 2-D float32 CPU input that is not such an observation raises
    ``ValueError``: there is no silent dense fallback for it. Other inputs (non-2-D, other dtypes
    or devices) use the dense product (numpy's BLAS on the CPU, ``BlasLinear``).
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        bias: bool = True,
        n_planes: int | None = None,
        device=None,
        dtype=None,
    ) -> None:
        super().__init__(in_features, out_features, bias=bias, device=device, dtype=dtype)
        self._cache: tuple | None = None  # (weight copy, bias copy, tables) for inference
        self.n_planes, self.plane = infer_layout(in_features, n_planes)

    def fast_path(self, x: torch.Tensor) -> bool:
        """Whether ``x`` goes through the sum of weight rows (else the dense product)."""
        return x.dim() == 2 and self.weight.dtype == torch.float32 and x.device.type == "cpu"

    def extract(self, x: torch.Tensor) -> CSR:
        """The CSR of ``x``; ``ValueError`` if ``x`` is not a batch of the game's observations."""
        return extract_csr(x, self.n_planes, self.plane)

    def forward_csr(self, x: torch.Tensor, csr: CSR) -> torch.Tensor:
        """The layer from ``csr``, the CSR of ``x`` (``x`` is read only for an input gradient)."""
        tables = None if torch.is_grad_enabled() else self.inference_tables()
        return _OneHotLinearFn.apply(x, self.weight, self.bias, csr, tables)

    def inference_tables(self) -> tuple:
        """The gather tables of the current parameters, rebuilt only when they changed (rollouts
        call the layer 64 times between two optimiser steps; the weight is compared by value,
        about a quarter of the rebuild, since torch's fused Adam does not bump ``_version``)."""
        w = self.weight.detach().numpy()
        b = None if self.bias is None else self.bias.detach().numpy()
        c = self._cache
        if c is not None and np.array_equal(c[0], w) and (b is None or np.array_equal(c[1], b)):
            return c[2]
        tables = gather_tables(self.weight, self.bias, self.n_planes, self.plane)
        self._cache = (w.copy(), None if b is None else b.copy(), tables)
        return tables

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.fast_path(x):
            return super().forward(x)
        return self.forward_csr(x, self.extract(x))

    def extra_repr(self) -> str:
        return super().extra_repr() + f", planes={self.n_planes}, cells={self.plane}"


def onehot_first_layer(seq: nn.Sequential, n_planes: int | None = None) -> OneHotLinear:
    """Replace the first ``nn.Linear`` of ``seq`` by a ``OneHotLinear`` sharing its parameters
    (no new random numbers drawn: the RNG stream stays that of the plain network)."""
    for k, m in enumerate(seq):
        if isinstance(m, nn.Linear):
            if isinstance(m, OneHotLinear):
                return m
            seq[k] = relink_linear(m, OneHotLinear, n_planes=n_planes)
            return seq[k]
    raise ValueError("no nn.Linear layer to replace")
