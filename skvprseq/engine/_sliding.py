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
the rank of the best correct candidate.
"""

import numpy as np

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


def _sliding_max(keys, k):
    """``out[:, j] = max(keys[:, j : j + k])`` for every ``j`` with a full run (van Herk)."""
    n_rows, n = keys.shape
    n_runs = -(-n // k)
    padded = np.full((n_rows, n_runs * k), np.iinfo(np.int64).min, dtype=np.int64)
    padded[:, :n] = keys
    runs = padded.reshape(n_rows, n_runs, k)
    prefix = np.maximum.accumulate(runs, axis=2).reshape(n_rows, -1)
    suffix = np.maximum.accumulate(runs[:, :, ::-1], axis=2)[:, :, ::-1].reshape(n_rows, -1)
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


def _range_max(blocks, table, row, start, stop, origin, delta):
    """The largest value of each row's columns ``start .. stop - 1`` (-inf where empty)."""
    n_blocks = blocks.shape[1]
    first = (start - origin) // delta
    last = (stop - 1 - origin) // delta
    cells = np.arange(delta)
    # The first and last blocks, masked to the range; the whole blocks between, by the
    # sparse table of block maxima.
    head = blocks[row, np.clip(first, 0, n_blocks - 1)]
    head_columns = origin + delta * first[:, None] + cells
    head = np.where(
        (head_columns >= start[:, None]) & (head_columns < stop[:, None]), head, -np.inf
    ).max(axis=1)
    tail = blocks[row, np.clip(last, 0, n_blocks - 1)]
    tail_columns = origin + delta * last[:, None] + cells
    tail = np.where(
        (tail_columns >= start[:, None]) & (tail_columns < stop[:, None]) & (last > first)[:, None],
        tail,
        -np.inf,
    ).max(axis=1)
    middle = np.full(len(row), -np.inf, dtype=blocks.dtype)
    count = last - first - 1
    some = count > 0
    if some.any():
        level = np.floor(np.log2(np.maximum(count, 1))).astype(np.intp)
        span = 1 << level
        lo = np.clip(first + 1, 0, n_blocks - 1)
        hi = np.clip(last - span, 0, n_blocks - 1)
        value = np.maximum(table[level, row, lo], table[level, row, hi])
        middle[some] = value[some]
    result = np.maximum(np.maximum(head, tail), middle)
    return np.where(stop > start, result, -np.inf)


def _sparse_table(block_max, levels):
    """``table[l, :, j] = max(block_max[:, j : j + 2**l])`` (clipped at the end)."""
    table = np.empty((levels, *block_max.shape), dtype=block_max.dtype)
    table[0] = block_max
    for level in range(1, levels):
        half = 1 << (level - 1)
        table[level] = table[level - 1]
        np.maximum(table[level, :, :-half], table[level - 1, :, half:], out=table[level, :, :-half])
    return table


def sliding_best(values, rows, starts, size, delta, exclusion=None, truth=None):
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
        if exclusion is None:
            continue
        # The strength: the best score against the best outside its exclusion zone.
        score = values[rows[group], chosen]
        levels = max(1, int(np.floor(np.log2(max(k, 1)))) + 1)
        table = _sparse_table(block_max, levels)
        window_stop = starts[group] + size
        left = _range_max(
            blocks,
            table,
            row_of,
            starts[group],
            np.maximum(chosen - exclusion, starts[group]),
            origin,
            delta,
        )
        right = _range_max(
            blocks,
            table,
            row_of,
            np.minimum(chosen + exclusion + 1, window_stop),
            window_stop,
            origin,
            delta,
        )
        strength[group] = score - np.maximum(left, right)
        if truth is not None:
            rank[group] = _ranks(values, truth, rows[group], starts[group], size)
    return best, strength, rank


def _ranks(values, truth, rows, starts, size):
    """1 + the window's candidates scoring strictly higher than its best correct one, 0
    where the window holds none.

    Where the window holds every correct candidate of its row, its best correct score is the
    row's, and the count is a difference of prefix counts along the row; the few windows
    that cut a row's correct candidates are counted directly.
    """
    unique_rows, row_of = np.unique(rows, return_inverse=True)
    part = values[unique_rows]
    correct = truth[unique_rows]
    best_correct = np.where(correct, part, -np.inf).max(axis=1)
    above = np.zeros((len(unique_rows), part.shape[1] + 1), dtype=np.int32)
    np.cumsum(part > best_correct[:, None], axis=1, out=above[:, 1:])
    correct_count = np.zeros_like(above)
    np.cumsum(correct, axis=1, out=correct_count[:, 1:])
    stops = starts + size
    inside = correct_count[row_of, stops] - correct_count[row_of, starts]
    whole = inside == correct_count[row_of, -1]
    rank = np.where(inside > 0, 1 + above[row_of, stops] - above[row_of, starts], 0)
    cut = np.flatnonzero((inside > 0) & ~whole)
    if cut.size:
        columns = starts[cut, None] + np.arange(size)
        window = part[row_of[cut, None], columns]
        good = correct[row_of[cut, None], columns]
        threshold = np.where(good, window, -np.inf).max(axis=1)
        rank[cut] = 1 + (window > threshold[:, None]).sum(axis=1)
    return rank
