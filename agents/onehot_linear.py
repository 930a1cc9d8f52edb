"""The paper network's first layer, exact and fast for the game's one-hot observation.

The observation of ``D = C * P + 1`` floats is one-hot (``agents.first_layer``): ``P = (n+1)^2``
cells, planes 0..3 healthy / on fire / burnt / wall with exactly one of them set per cell,
planes 4..C-1 one cell per other agent, and last ``t / horizon``. With ``W0`` the healthy
plane's columns, for such an ``x``

    W x + b = (b + sum_c W0[:, c]) + sum_{(ch >= 1, c) set} (W_ch[:, c] - [ch <= 3] W0[:, c]) + t w_t

so a row costs one weight row per wall cell, burning or burnt tree and other agent (about 50 to
200 of them) instead of 1281 products. ``OneHotLinear`` is an ``nn.Linear`` (same parameters,
layout, initialisation, state dict) computed that way with numba kernels, forward and backward:

- ``extract_csr``: one pass over the floats gives, per row, the set entries of planes 1..C-1 as
  plane-relative indices ``(ch - 1) * P + c`` (CSR: row pointers + indices) and the time; it also
  checks that the input is one of these observations (every non-time entry 0 or 1, planes 0..3
  summing to 1 per cell) and raises ``ValueError`` otherwise: other inputs are not supported.
- forward: ``out = base + sum of delta-table rows + t * w_t``, the delta table ``((C-1) P, H)``
  (``W_ch - W0`` for the tree/wall planes, ``W_ch`` for agent planes) rebuilt from the current
  weight at every call (a transposed copy, cheap next to the layer).
- backward: the exact weight and bias gradients: the output gradients summed into the
  delta-table gradient (per table row over the batch rows holding it: the CSR's transpose,
  computed once for both nets), mapped back (agent and tree/wall columns are their delta rows; a healthy
  column is the total output gradient minus its cell's three tree/wall rows; the time column is
  ``g^T t``; the bias ``sum g``). The input gradient, only when asked for, is the dense ``g W``.

``OneHotMlpPolicy`` is SB3's ``ActorCriticPolicy`` with ``OneHotMlpExtractor``: the MLP extractor
with both first layers replaced, extracting the CSR once per forward and feeding it to the policy
and the value net, and the hidden layers and tanh computed by numpy (``agents.blas_layers``: tanh 7x,
matmul about 1.2x torch's CPU kernels here). The layout ``(C, P)`` is read off ``D`` (the largest square ``P`` with
``(D - 1) / P >= 4`` planes), or given as ``policy_kwargs: {onehot_planes: C}``; a wrong layout
fails the one-hot check rather than giving wrong numbers.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import torch
from numba import njit
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from torch import nn

from .bf16_layers import bf16_layers
from .blas_layers import BlasLinear, blas_layers, relink_linear
from .hyperparams import HIDDEN_DTYPES
from .row_sums import add_rows

__all__ = [
    "OneHotLinear",
    "OneHotMlpExtractor",
    "OneHotMlpPolicy",
    "extract_csr",
    "infer_layout",
    "onehot_first_layer",
]


# ---- numba kernels ----------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _extract_kernel(x, n_planes, plane, side, indptr, idx, t, walls):  # pragma: no cover - compiled
    """CSR of the set entries of planes 1..C-1 of every row of ``x``; returns the first row that
    is not a one-hot observation, or -1.

    Entry ``(ch - 1) * P + c`` per set cell of plane ch, except that a wall plane holding exactly
    one full row r0 and one full column c0 (every observation of the game: the walls fold onto
    one row and one column of the torus) gives the single entry ``(C - 1) * P + r0 * side + c0``
    (a row of the cross table) instead of ``2 * side - 1``.
    """
    n_rows = x.shape[0]
    last = x.shape[1] - 1
    wall_off = 3 * plane
    cross = (n_planes - 1) * plane
    k = 0
    bad = -1
    for b in range(n_rows):
        indptr[b] = k
        row = x[b]
        flag = False
        n3 = 0
        for c in range(plane):
            v0 = row[c]
            v1 = row[plane + c]
            v2 = row[2 * plane + c]
            v3 = row[wall_off + c]
            idx[k] = c
            k += v1 != 0
            idx[k] = plane + c
            k += v2 != 0
            walls[n3] = c
            n3 += v3 != 0
            # one-hot: each value 0 or 1 and the four summing to 1 (NaN fails both)
            flag |= (
                (v0 * (v0 - 1) != 0)
                | (v1 * (v1 - 1) != 0)
                | (v2 * (v2 - 1) != 0)
                | (v3 * (v3 - 1) != 0)
                | (v0 + v1 + v2 + v3 != 1)
            )
        # is the wall plane a cross (one full row, one full column)?
        r0 = -1
        c0 = -1
        if n3 == 2 * side - 1 and side > 1:
            for q in range(n3 - side + 1):  # walls is sorted: a full row is side consecutive cells
                if walls[q] % side == 0 and walls[q + side - 1] == walls[q] + side - 1:
                    r0 = walls[q] // side
                    break
            if r0 >= 0:
                for q in range(n3):
                    if walls[q] // side != r0:
                        c0 = walls[q] % side
                        break
                if c0 >= 0:
                    for r in range(side):
                        if row[wall_off + r * side + c0] == 0:
                            c0 = -1
                            break
        if c0 >= 0:
            idx[k] = cross + r0 * side + c0
            k += 1
        else:
            for q in range(n3):
                idx[k] = 2 * plane + walls[q]
                k += 1
        for ch in range(4, n_planes):
            off = ch * plane
            rel = (ch - 1) * plane
            for c in range(plane):
                v = row[off + c]
                idx[k] = rel + c
                k += v != 0
                flag |= v * (v - 1) != 0
        t[b] = row[last]
        if flag and bad < 0:
            bad = b
    indptr[n_rows] = k
    return bad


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
def _csc_kernel(indptr, idx, colptr, rows):  # pragma: no cover - compiled
    """The transpose of the CSR: per table row j, the batch rows whose entries include j."""
    n_rows = indptr.shape[0] - 1
    n_cols = colptr.shape[0] - 1
    colptr[:] = 0
    for k in range(indptr[n_rows]):
        colptr[idx[k] + 1] += 1
    for j in range(n_cols):
        colptr[j + 1] += colptr[j]
    fill = colptr[:-1].copy()
    for b in range(n_rows):
        for k in range(indptr[b], indptr[b + 1]):
            j = idx[k]
            rows[fill[j]] = b
            fill[j] += 1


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


# ---- layout and extraction ---------------------------------------------------------------------
def infer_layout(in_features: int, n_planes: int | None = None) -> tuple[int, int]:
    """``(C, P)`` of an observation of ``in_features = C * P + 1`` floats.

    Given ``n_planes`` (C = 4 + agents - 1) it is checked; else the largest square ``P`` dividing
    ``D - 1`` with at least 4 planes (the grid is much larger than the number of agents here).
    """
    d = in_features - 1
    if n_planes is not None:
        if (
            n_planes < 4
            or d % n_planes
            or d // n_planes < 4
            or math.isqrt(d // n_planes) ** 2 != d // n_planes
        ):
            raise ValueError(
                f"onehot_planes = {n_planes} does not fit {in_features} = C * (n+1)^2 + 1 inputs"
            )
        return n_planes, d // n_planes
    for m in range(math.isqrt(d // 4), 1, -1):
        if d % (m * m) == 0:
            return d // (m * m), m * m
    raise ValueError(
        f"{in_features} inputs is no one-hot observation layout (C >= 4 planes of (n+1)^2 cells + 1)"
    )


class CSR:
    """The set entries of planes 1..C-1 of a batch: ``indptr (B+1,)``, ``idx`` int32, ``t (B,)``;
    ``csc()`` its transpose, computed once and shared by the policy and value backward passes."""

    __slots__ = ("indptr", "idx", "t", "n_planes", "plane", "_csc")

    def __init__(self, indptr, idx, t, n_planes: int, plane: int) -> None:
        self.indptr, self.idx, self.t, self.n_planes, self.plane = indptr, idx, t, n_planes, plane
        self._csc = None

    def csc(self) -> tuple[np.ndarray, np.ndarray]:
        """``(colptr (C P + 1,), rows)``: for table row j, the batch rows ``rows[colptr[j]:colptr[j+1]]``."""
        if self._csc is None:
            colptr = np.empty(self.n_planes * self.plane + 1, dtype=np.int64)
            rows = np.empty(int(self.indptr[-1]) + 1, dtype=np.int32)
            _csc_kernel(self.indptr, self.idx, colptr, rows)
            self._csc = (colptr, rows)
        return self._csc


def extract_csr(x: torch.Tensor, n_planes: int, plane: int) -> CSR:
    """CSR of a dense observation batch ``(B, C * P + 1)``; ``ValueError`` if it is not one-hot."""
    if x.dim() != 2 or x.shape[1] != n_planes * plane + 1:
        raise ValueError(f"expected observations (B, {n_planes * plane + 1}), got {tuple(x.shape)}")
    xn = x.detach()
    if xn.dtype != torch.float32:
        xn = xn.float()
    xn = xn.contiguous().numpy()
    n_rows = xn.shape[0]
    indptr = np.empty(n_rows + 1, dtype=np.int64)
    idx = np.empty(n_rows * (n_planes - 1) * plane + 1, dtype=np.int32)
    t = np.empty(n_rows, dtype=np.float32)
    walls = np.empty(plane, dtype=np.int64)
    bad = _extract_kernel(xn, n_planes, plane, math.isqrt(plane), indptr, idx, t, walls)
    if bad >= 0:
        raise ValueError(
            f"row {bad} is not a one-hot observation ({n_planes} planes of {plane} cells + time): "
            "OneHotLinear needs every non-time entry 0 or 1 and planes 0..3 summing to 1 per cell"
        )
    return CSR(indptr, idx, t, n_planes, plane)


# ---- the layer ----------------------------------------------------------------------------------
def _tables(weight: torch.Tensor, bias: torch.Tensor | None, n_planes: int, plane: int):
    """``(delta (C P, H), base (H,), w_time (H,))`` as contiguous float32 numpy arrays (see
    ``_tables_kernel``), from the current parameters."""
    w = weight.detach().contiguous().numpy()
    hidden = w.shape[0]
    delta = np.empty((n_planes * plane, hidden), dtype=np.float32)
    base = np.empty(hidden, dtype=np.float32)
    b = bias.detach().contiguous().numpy() if bias is not None else np.zeros(hidden, dtype=np.float32)
    _tables_kernel(w, b, n_planes, plane, math.isqrt(plane), delta, base)
    return delta, base, np.ascontiguousarray(w[:, -1])


class _OneHotLinearFn(torch.autograd.Function):
    """``(x, weight, bias, csr) -> x W^T + b`` with ``x`` given by its CSR (``x`` itself is only
    used for the input gradient, the dense ``g W``, when asked for)."""

    @staticmethod
    def forward(ctx, x, weight, bias, csr: CSR, tables=None):
        delta, base, w_time = tables or _tables(weight, bias, csr.n_planes, csr.plane)
        out = np.empty((csr.t.shape[0], weight.shape[0]), dtype=np.float32)
        _gather_kernel(csr.indptr, csr.idx, csr.t, delta, base, w_time, out)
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
        gdelta = np.empty((c * p, hidden), dtype=np.float32)
        gsum = np.empty(hidden, dtype=np.float32)
        gtime = np.empty(hidden, dtype=np.float32)
        _scatter_kernel(*csr.csc(), csr.t, g, gdelta, gsum, gtime)
        gw = np.empty((hidden, c * p + 1), dtype=np.float32)
        _grad_weight_kernel(gdelta, gsum, gtime, c, p, math.isqrt(p), gw)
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
    policy and value nets). Inputs that are not such observations raise ``ValueError`` when
    ``strict`` (the default); otherwise the layer warns once and computes them densely from then
    on (exact either way). Non-2-D inputs, other dtypes and devices use the dense product (numpy's
    BLAS on the CPU, ``BlasLinear``).
    """

    def __init__(self, in_features: int, out_features: int, bias: bool = True, n_planes: int | None = None,
                 strict: bool = True, device=None, dtype=None) -> None:  # fmt: skip
        super().__init__(in_features, out_features, bias=bias, device=device, dtype=dtype)
        self.strict = strict
        self.dense = False  # set once a non-strict layer met an input it cannot take
        self._cache: tuple | None = None  # (weight copy, bias copy, tables) for inference
        try:
            self.n_planes, self.plane = infer_layout(in_features, n_planes)
        except ValueError:
            if strict:
                raise
            self.n_planes, self.plane, self.dense = 0, 0, True

    def fast_path(self, x: torch.Tensor) -> bool:
        """Whether ``x`` goes through the sum of weight rows (else the dense product)."""
        return (
            not self.dense and x.dim() == 2 and self.weight.dtype == torch.float32 and x.device.type == "cpu"
        )

    def extract(self, x: torch.Tensor) -> CSR | None:
        """The CSR of ``x``; ``None`` (after a one-time warning) for a non-strict layer and an input
        that is not a one-hot observation."""
        try:
            return extract_csr(x, self.n_planes, self.plane)
        except ValueError as e:
            if self.strict:
                raise
            warnings.warn(f"{e}; computing this layer densely from now on", RuntimeWarning, stacklevel=2)
            self.dense = True
            return None

    def forward_csr(self, x: torch.Tensor, csr: CSR | None) -> torch.Tensor:
        if csr is None or not self.fast_path(x):
            return super().forward(x)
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
        tables = _tables(self.weight, self.bias, self.n_planes, self.plane)
        self._cache = (w.copy(), None if b is None else b.copy(), tables)
        return tables

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.fast_path(x):
            return super().forward(x)
        return self.forward_csr(x, self.extract(x))

    def extra_repr(self) -> str:
        return super().extra_repr() + f", planes={self.n_planes}, cells={self.plane}, strict={self.strict}"


def onehot_first_layer(seq: nn.Sequential, n_planes: int | None = None, strict: bool = True) -> OneHotLinear:
    """Replace the first ``nn.Linear`` of ``seq`` by a ``OneHotLinear`` sharing its parameters
    (no new random numbers drawn: the RNG stream stays that of the plain network)."""
    for k, m in enumerate(seq):
        if isinstance(m, nn.Linear):
            if isinstance(m, OneHotLinear):
                return m
            seq[k] = relink_linear(m, OneHotLinear, n_planes=n_planes, strict=strict)
            return seq[k]
    raise ValueError("no nn.Linear layer to replace")


def _first_onehot(seq: nn.Sequential) -> OneHotLinear | None:
    return seq[0] if len(seq) and isinstance(seq[0], OneHotLinear) else None


def _rest(seq: nn.Sequential, h: torch.Tensor) -> torch.Tensor:
    for m in list(seq)[1:]:
        h = m(h)
    return h


_ONLY_CSR = (
    "observations without their values (onehot_only, from OneHotRolloutBuffer(dense_obs=False)) "
    "reached a layer that cannot take their CSR; build the buffer with dense_obs=True for this policy"
)


class OneHotMlpExtractor(MlpExtractor):
    """SB3's ``MlpExtractor`` whose policy and value first layers are ``OneHotLinear`` and whose
    other dense layers and tanh run in numpy (``agents.blas_layers``) or bfloat16
    (``agents.bf16_layers``); its ``forward`` extracts the CSR once for both nets. A batch that
    carries its CSR (``onehot_csr``, from ``agents.onehot_buffer``) is not rescanned; one marked
    ``onehot_only`` (the buffer's placeholder for observations it did not copy) must carry it."""

    def __init__(self, feature_dim, net_arch, activation_fn, device="auto", n_planes: int | None = None,
                 strict: bool = False, hidden_dtype: str = "float32") -> None:  # fmt: skip
        super().__init__(feature_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        for seq in (self.policy_net, self.value_net):
            if len(seq):
                onehot_first_layer(seq, n_planes, strict)
                blas_layers(seq)
                if hidden_dtype == "bfloat16":
                    bf16_layers(seq)

    def _csr(self, features: torch.Tensor, layer: OneHotLinear) -> CSR | None:
        """The batch's CSR: the one it carries if it fits ``layer``, else extracted now."""
        csr = getattr(features, "onehot_csr", None)
        fits = csr is not None and (csr.n_planes, csr.plane, csr.t.shape[0]) == (
            layer.n_planes,
            layer.plane,
            features.shape[0],
        )
        if not fits and getattr(features, "onehot_only", False):
            raise RuntimeError(_ONLY_CSR)
        return csr if fits else layer.extract(features)

    def _fast(self, features: torch.Tensor, *layers: OneHotLinear | None) -> bool:
        ok = all(m is not None and m.fast_path(features) for m in layers)
        if not ok and getattr(features, "onehot_only", False):
            raise RuntimeError(_ONLY_CSR)
        return ok

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        pi, vf = _first_onehot(self.policy_net), _first_onehot(self.value_net)
        if not self._fast(features, pi, vf):
            return super().forward(features)
        csr = self._csr(features, pi)
        if csr is None:
            vf.dense = True
        latent_pi = _rest(self.policy_net, pi.forward_csr(features, csr))
        latent_vf = _rest(self.value_net, vf.forward_csr(features, csr))
        return latent_pi, latent_vf

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        pi = _first_onehot(self.policy_net)
        if not self._fast(features, pi):
            return super().forward_actor(features)
        return _rest(self.policy_net, pi.forward_csr(features, self._csr(features, pi)))

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        vf = _first_onehot(self.value_net)
        if not self._fast(features, vf):
            return super().forward_critic(features)
        return _rest(self.value_net, vf.forward_csr(features, self._csr(features, vf)))


class OneHotMlpPolicy(ActorCriticPolicy):
    """SB3's MLP actor-critic with the first policy and value layers computed as sums of weight
    rows (``OneHotLinear``): the same network, parameters, initialisation and maths as
    ``MlpPolicy`` for the game's observations.

    Extra keywords: ``onehot_planes`` (C; read off the input size if omitted),
    ``onehot_strict`` (default False: an observation that is not the game's one-hot layout, e.g.
    the central learner's global state, makes the layers warn once and run densely, still exact;
    True: raise ``ValueError``) and ``hidden_dtype`` (``float32``, the default and exact, or
    ``bfloat16``: the hidden layers' products in bfloat16, ``agents.bf16_layers``; the first
    layers stay exact float32)."""

    def __init__(
        self, *args, onehot_planes: int | None = None, onehot_strict: bool = False,
        hidden_dtype: str = "float32", **kwargs,
    ) -> None:  # fmt: skip
        if hidden_dtype not in HIDDEN_DTYPES:
            raise ValueError(
                f"policy_kwargs.hidden_dtype = {hidden_dtype!r}: expected one of {HIDDEN_DTYPES}"
            )
        self.onehot_planes = onehot_planes
        self.onehot_strict = onehot_strict
        self.hidden_dtype = hidden_dtype
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = OneHotMlpExtractor(
            self.features_dim, net_arch=self.net_arch, activation_fn=self.activation_fn, device=self.device,
            n_planes=self.onehot_planes, strict=self.onehot_strict, hidden_dtype=self.hidden_dtype,
        )  # fmt: skip

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(
            onehot_planes=self.onehot_planes, onehot_strict=self.onehot_strict, hidden_dtype=self.hidden_dtype
        )
        return data
