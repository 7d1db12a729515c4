"""The best candidate of windows that slide along a query's row of sequence scores.

Consecutive chunks' reference windows start a constant ``delta`` frames apart, so every window
of a query's row starts on one grid of ``delta`` columns: cut the row into blocks of
``delta`` candidates on that grid, and a window of ``m`` candidates is ``m // delta`` whole
blocks and the head of one more. Each block's maximum is taken once; the maximum of ``k``
consecutive blocks for every window at once is a sliding maximum (van Herk and Gil-Werman:
prefix and suffix maxima within runs of ``k`` blocks). The cost per query row is then about
a few passes over its row, whatever the window's size, instead of one pass per window
(``m / step`` windows of ``m`` candidates).

The answers are those of :func:`~skvprseq.engine._matching.window_best` exactly: the same
candidate (ties to the smallest index: maxima are compared as keys that order equal scores by
their column, the smaller first), its hypothesis strength from the same float32 scores, and
the rank of the best correct candidate. Callers validate.
"""

import numpy as np

from ._matching import running_count, window_pairs, window_ranks

# Keys: the score's bits, ordered as the floats are, in the high 32 bits; the column,
# reversed so that the smaller wins a tie, in the low 32.
_LOW = np.int64(0xFFFFFFFF)


def _keys(values, columns):
    """int64 keys whose maximum is the largest value at the smallest column."""
    bits = values.view(np.int32).astype(np.int64)
    ordered = bits ^ ((bits >> 31) & 0x7FFFFFFF)  # monotone in the value
    return (ordered << 32) | (_LOW - columns)


def _columns(keys):
    return _LOW - (keys & _LOW)


def _running_max(runs, reverse=False):
    """Maxima from the start (or, ``reverse``, to the end) of each run along the last axis.

    The runs are short: one vectorized maximum per position of a run, over a transposed
    copy, is many times faster than ``np.maximum.accumulate`` (which does not vectorize).
    """
    along_first = np.moveaxis(runs, -1, 0)
    along_first = np.ascontiguousarray(along_first[::-1] if reverse else along_first)
    for position in range(1, len(along_first)):
        np.maximum(along_first[position - 1], along_first[position], out=along_first[position])
    if reverse:
        along_first = along_first[::-1]
    return np.ascontiguousarray(np.moveaxis(along_first, 0, -1))


def _sliding_max(keys, k):
    """``out[:, j] = max(keys[:, j : j + k])`` for every ``j`` with a full run (van Herk)."""
    n_rows, n = keys.shape
    n_runs = -(-n // k)
    padded = np.full((n_rows, n_runs * k), np.iinfo(np.int64).min, dtype=np.int64)
    padded[:, :n] = keys
    runs = padded.reshape(n_rows, n_runs, k)
    prefix = _running_max(runs).reshape(n_rows, -1)
    suffix = _running_max(runs, reverse=True).reshape(n_rows, -1)
    return np.maximum(suffix[:, : n - k + 1], prefix[:, k - 1 : n])


def _blocks(values, origin, delta):
    """``values`` (rows x width) cut into blocks of ``delta`` columns from ``origin``, padded
    with -inf: shape (rows, n_blocks, delta), and the column of each block's first cell."""
    n_rows, width = values.shape
    n_blocks = -(-(width - origin) // delta) + 1
    padded = np.full((n_rows, n_blocks * delta), -np.inf, dtype=values.dtype)
    inside = min(width - origin, n_blocks * delta)
    padded[:, :inside] = values[:, origin : origin + inside]
    return padded.reshape(n_rows, n_blocks, delta), origin + delta * np.arange(n_blocks)


def _sparse_table(block_max, levels):
    """``table[l, :, j] = max(block_max[:, j : j + 2**l])`` (clipped at the end)."""
    table = np.empty((levels, *block_max.shape), dtype=block_max.dtype)
    table[0] = block_max
    for level in range(1, levels):
        half = 1 << (level - 1)
        table[level] = table[level - 1]
        np.maximum(table[level, :, :-half], table[level - 1, :, half:], out=table[level, :, :-half])
    return table


def _blocks_max(table, row, first, stop):
    """The largest block maximum of blocks ``first .. stop - 1`` of each row (-inf where
    there are none), from the sparse ``table``."""
    count = stop - first
    level = np.floor(np.log2(np.maximum(count, 1))).astype(np.intp)
    last = table.shape[2] - 1
    value = np.maximum(
        table[level, row, np.clip(first, 0, last)],
        table[level, row, np.clip(stop - (1 << level), 0, last)],
    )
    return np.where(count > 0, value, -np.inf)


def _strength(
    blocks, block_max, row_values, row_of, starts, chosen, size, delta, origin, exclusion
):
    """The best score minus the best score of its window farther than ``exclusion`` from it.

    A window is whole blocks ``first .. first + k - 1`` and the head of block ``first + k``.
    The zone around the best cuts it into a part before the zone (whole blocks, then the
    head of the block the zone starts in) and a part after it (the tail of the block the zone
    ends in, whole blocks, then the window's head block): prefix and suffix maxima within
    blocks and a sparse table of block maxima give each. Where the zone ends inside the
    window's last, partial block, the cells left there are read directly.
    """
    k, remainder = divmod(size, delta)
    n_blocks = blocks.shape[1]
    prefix = _running_max(blocks)
    suffix = _running_max(blocks, reverse=True)
    table = _sparse_table(block_max, int(np.log2(max(k, 1))) + 1)
    first = (starts - origin) // delta
    stop = starts + size
    last = first + k  # the window's partial head block (or the block past it)
    # Before the zone: the cells starts .. zone_start - 1.
    zone_start = np.maximum(chosen - exclusion, starts)
    block, offset = np.divmod(zone_start - origin, delta)
    before = _blocks_max(table, row_of, first, block)
    head = prefix[row_of, np.minimum(block, n_blocks - 1), np.maximum(offset - 1, 0)]
    before = np.maximum(before, np.where(offset > 0, head, -np.inf))
    # After the zone: the cells zone_stop .. stop - 1.
    zone_stop = np.minimum(chosen + exclusion + 1, stop)
    block, offset = np.divmod(zone_stop - origin, delta)
    whole = block < last  # the zone ends in one of the window's whole blocks
    tail = suffix[row_of, np.minimum(block, n_blocks - 1), offset]
    after = np.where(whole, tail, -np.inf)
    after = np.maximum(after, _blocks_max(table, row_of, np.minimum(block + 1, last), last))
    if remainder:
        window_head = prefix[row_of, np.minimum(last, n_blocks - 1), remainder - 1]
        after = np.maximum(after, np.where(whole, window_head, -np.inf))
        inside = np.flatnonzero(~whole & (zone_stop < stop))
        if inside.size:
            cells = zone_stop[inside, None] + np.arange(remainder)
            read = row_values[row_of[inside, None], np.minimum(cells, row_values.shape[1] - 1)]
            read = np.where(cells < stop[inside, None], read, -np.inf).max(axis=1)
            after[inside] = np.maximum(after[inside], read)
    score = row_values[row_of, chosen]
    return score - np.maximum(before, after)


def sliding_best(values, rows, starts, size, delta, exclusion=None, truth=None, truth_count=None):
    """Best candidate of windows of ``size`` columns of rows of ``values``.

    Parameters
    ----------
    values : ndarray of float32, shape (n_rows, width)
        One length's sequence scores of a band.
    rows, starts : ndarray of int, shape (n_windows,)
        Each window's row and first column; all windows of a row start on one grid of
        ``delta`` columns, and every window lies inside the row.
    size, delta : int
        Candidates per window, and the grid's spacing (``delta >= 1``).
    exclusion : int, optional
        With it, also the hypothesis strength: the best score minus the best farther than
        ``exclusion`` columns from it (``+inf`` where none is that far).
    truth : ndarray of bool, shape (n_rows, width), optional
        With ``exclusion``: the correct candidates, for the rank of each window's best correct
        one (1 + the candidates scoring strictly higher; 0 where none is correct).
    truth_count : tuple, optional
        :func:`~skvprseq.engine._matching.running_count` of ``truth``, when known: the same
        for every length.

    Returns
    -------
    best : ndarray of int, shape (n_windows,)
        The best candidate's offset in its window (ties to the smallest).
    strength, rank : ndarrays of shape (n_windows,), or None
    """
    # -0.0 and 0.0 are equal scores: one key for both.
    values = values + np.float32(0)
    n_windows = len(rows)
    best = np.empty(n_windows, dtype=np.intp)
    strength = None if exclusion is None else np.empty(n_windows, dtype=values.dtype)
    rank = None if truth is None else np.empty(n_windows, dtype=np.int32)
    k, remainder = divmod(size, delta)
    residue = starts % delta
    # Each row's windows share one residue: its row's grid.
    row_residue = np.full(len(values), -1, dtype=np.intp)
    row_residue[rows] = residue
    position = np.empty(len(values), dtype=np.intp)
    for origin in range(delta):
        group_rows = np.flatnonzero(row_residue == origin)
        if group_rows.size == 0:
            continue
        position[group_rows] = np.arange(len(group_rows))
        group = np.flatnonzero(residue == origin)
        row_of = position[rows[group]]
        blocks, block_start = _blocks(values[group_rows], origin, delta)
        block_argmax = blocks.argmax(axis=2)
        block_max = np.take_along_axis(blocks, block_argmax[..., None], axis=2)[..., 0]
        block_keys = _keys(block_max, block_start + block_argmax)
        first_block = (starts[group] - origin) // delta
        candidates = []
        if k:
            window_keys = _sliding_max(block_keys, k)
            candidates.append(window_keys[row_of, first_block])
        if remainder:
            head = blocks[:, :, :remainder]
            head_argmax = head.argmax(axis=2)
            head_max = np.take_along_axis(head, head_argmax[..., None], axis=2)[..., 0]
            head_keys = _keys(head_max, block_start + head_argmax)
            candidates.append(head_keys[row_of, first_block + k])
        chosen = _columns(np.maximum.reduce(candidates))
        best[group] = chosen - starts[group]
        if exclusion is not None:
            strength[group] = _strength(
                blocks,
                block_max,
                values[group_rows],
                row_of,
                starts[group],
                chosen,
                size,
                delta,
                origin,
                exclusion,
            )
    if truth is not None:
        if truth_count is None:
            truth_count = running_count(truth)
        rank[:] = window_ranks(values, truth, truth_count, rows, starts, size)
    return best, strength, rank


def sliding_window_best(
    scores, row_offset, col_offset, query_size, reference_size, exclusion=None, truth=None, skew=1
):
    """:func:`~skvprseq.engine._matching.window_best` by :func:`sliding_best`, one length at
    a time: the same arguments and answers, for chunks evenly spaced along the band."""
    rows, starts = window_pairs(row_offset, col_offset, query_size, skew)
    # Every window of a row starts on the grid of the spacing of the reference windows.
    delta = int(np.gcd.reduce(np.abs(np.diff(col_offset + skew * row_offset))))
    shape = (scores.shape[0], len(row_offset), query_size)
    best = np.empty(shape, dtype=np.intp)
    strength = None if exclusion is None else np.empty(shape, dtype=np.float32)
    rank = None if truth is None else np.empty(shape, dtype=np.int32)
    truth_count = None if truth is None else running_count(truth)
    for index, values in enumerate(scores):
        found, gap, ranks = sliding_best(
            values, rows, starts, reference_size, max(delta, 1), exclusion, truth, truth_count
        )
        best[index] = found.reshape(shape[1:])
        if strength is not None:
            strength[index] = gap.reshape(shape[1:])
        if rank is not None:
            rank[index] = ranks.reshape(shape[1:])
    return best, strength, rank
