"""The inner loop of every one-hot layer here: add a list of table rows into an accumulator.

``add_rows(acc, table, idx, start, end)`` does ``acc += sum(table[idx[q]] for q in start..end)``,
eight rows per pass (fewer loads and stores of ``acc``; about 10% faster than four at a time
here), then the rest one by one. Numba inlines it into the kernels that call it
(``agents.kernels.onehot_linear``, ``agents.inference.first_layer``).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True, inline="always")
def add_rows(acc, table, idx, start, end):  # pragma: no cover - compiled
    hidden = acc.shape[0]
    q = start
    while q + 8 <= end:
        r0 = table[idx[q]]
        r1 = table[idx[q + 1]]
        r2 = table[idx[q + 2]]
        r3 = table[idx[q + 3]]
        r4 = table[idx[q + 4]]
        r5 = table[idx[q + 5]]
        r6 = table[idx[q + 6]]
        r7 = table[idx[q + 7]]
        for h in range(hidden):
            acc[h] += ((r0[h] + r1[h]) + (r2[h] + r3[h])) + ((r4[h] + r5[h]) + (r6[h] + r7[h]))
        q += 8
    while q < end:
        r0 = table[idx[q]]
        for h in range(hidden):
            acc[h] += r0[h]
        q += 1
