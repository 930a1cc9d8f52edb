"""The one-hot observation as a sparse row set (CSR), extracted once and shared.

``extract_csr`` reads a dense observation batch ``(B, C P + 1)`` (layout: ``wildfire.layout``)
in one pass and keeps, per row, the set entries of planes 1..C-1 as plane-relative indices
``(ch - 1) P + c`` plus the time; it also checks that every row is such an observation (every
non-time entry 0 or 1, planes 0..3 summing to 1 per cell) and raises ``ValueError`` otherwise.
``CSR.csc`` is its transpose (per entry, the rows holding it), for the weight gradient;
``take_rows`` cuts a minibatch's rows out of a rollout's CSR.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from numba import njit

from wildfire.layout import N_CELL_PLANES, WALL_PLANE

__all__ = ["CSR", "OneHotBatch", "extract_csr", "onehot_batch", "take_rows"]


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
    wall_off = WALL_PLANE * plane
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
        r0, c0 = _wall_cross(row, walls, n3, side, wall_off)
        if c0 >= 0:
            idx[k] = cross + r0 * side + c0
            k += 1
        else:
            for q in range(n3):
                idx[k] = 2 * plane + walls[q]
                k += 1
        for ch in range(N_CELL_PLANES, n_planes):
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
def _wall_cross(row, walls, n3, side, wall_off):  # pragma: no cover - compiled
    """``(r0, c0)`` if the wall plane of ``row`` (its ``n3`` set cells sorted in ``walls``) is one
    full row r0 and one full column c0; ``c0`` is -1 otherwise."""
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
    return r0, c0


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


@njit(cache=True, nogil=True)
def _take_kernel(indptr, idx, rows, out_ptr, out_idx):  # pragma: no cover - compiled
    k = 0
    for j in range(rows.shape[0]):
        out_ptr[j] = k
        r = rows[j]
        for q in range(indptr[r], indptr[r + 1]):
            out_idx[k] = idx[q]
            k += 1
    out_ptr[rows.shape[0]] = k


def take_rows(csr: CSR, rows: np.ndarray) -> CSR:
    """The CSR of rows ``rows`` (in that order) of ``csr``."""
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    nnz = int((csr.indptr[rows + 1] - csr.indptr[rows]).sum())
    out_ptr = np.empty(rows.shape[0] + 1, dtype=np.int64)
    out_idx = np.empty(nnz + 1, dtype=np.int32)
    _take_kernel(csr.indptr, csr.idx, rows, out_ptr, out_idx)
    return CSR(out_ptr, out_idx, csr.t[rows], csr.n_planes, csr.plane)


class OneHotBatch(torch.Tensor):
    """A minibatch of observations that carries its CSR as a typed field (``csr``), as the rollout
    buffer hands it to the policy. torch functions are not overridden, so anything torch derives
    from it is a plain tensor: only this very object carries the CSR, and a derived copy can never
    pass for it. ``has_values`` False marks a placeholder of the right shape whose values were not
    copied (zero strides, all zeros): it must be read through its CSR, never densely."""

    __torch_function__ = torch._C._disabled_torch_function_impl
    csr: CSR | None = None
    has_values: bool = True


def onehot_batch(obs: torch.Tensor, csr: CSR, has_values: bool = True) -> OneHotBatch:
    """``obs`` (same storage) as a ``OneHotBatch`` carrying ``csr``."""
    if csr.t.shape[0] != obs.shape[0]:
        raise ValueError(f"a CSR of {csr.t.shape[0]} rows cannot carry a batch of {obs.shape[0]}")
    batch = obs.as_subclass(OneHotBatch)
    batch.csr, batch.has_values = csr, has_values
    return batch
