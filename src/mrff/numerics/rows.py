"""Writing one row along many: block copies that stay in the cache."""

from __future__ import annotations

import numpy as np

#: Size of the block :func:`repeat_row` copies along (fits the L2 cache).
REPEAT_BYTES = 256 * 1024

#: Fewest rows for which :func:`fill_rows` copies blocks instead of broadcasting.
BLOCK_ROWS = 4096


def repeat_row(rows: np.ndarray) -> None:
    """``rows[1:] = rows[0]`` by contiguous block copies: the row is doubled up to a block
    of about :data:`REPEAT_BYTES` (it stays in the cache), then the block is copied along.
    Broadcasting a short row row by row is ~1.6-10x slower than writing the memory."""
    total = rows.shape[0]
    filled = 1
    block = max(1, REPEAT_BYTES // max(rows[0].nbytes, 1))
    while filled < min(block, total):
        more = min(filled, total - filled)
        rows[filled : filled + more] = rows[:more]
        filled += more
    while filled < total:
        more = min(block, total - filled)
        rows[filled : filled + more] = rows[:more]
        filled += more


def fill_rows(rows: np.ndarray, value) -> None:
    """``rows[:] = value`` (a row, or a scalar), by :func:`repeat_row` when there are many."""
    if rows.shape[0] < BLOCK_ROWS:
        rows[...] = value
        return
    rows[0] = value
    repeat_row(rows)
