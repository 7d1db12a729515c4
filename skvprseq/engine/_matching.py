"""The best candidate of every chunk's window: the candidate windows of a band's chunks, the
argmax (ties to the smallest index) and the hypothesis strength of the match, and the band
geometry of a run of chunks.

The sweep works in diagonal coordinates (a sequence starting at ``(i, j)`` reads the frame
similarities around the diagonal ``j - i``): a *band* ``B[a, t] = S[lo + a, lo + a + d0 + t]``
holds, for the query frames ``lo, lo + 1, ...``, the diagonals ``d0 .. d0 + width - 1`` that
their chunks' reference windows reach, and every chunk's candidate block is a strided view of
the band's sequence scores. Nothing of size ``n_query x n_reference`` is built. Callers
validate.
"""

import numpy as np
from numpy.lib.stride_tricks import as_strided


def _candidate_windows(scores, row_offset, col_offset, query_size, reference_size, skew=1):
    """Each chunk's candidate block, as read-only strided views of ``scores``.

    Chunk ``c``'s block ``scores[:, row_offset[c] + a, col_offset[c] + t - skew * a]`` (``a``
    its query, ``t`` its reference frame; ``skew`` that of the band) is a strided view.
    Yields ``(chunks, view)``: one view of shape ``(n_lengths, n_chunks, query_size,
    reference_size)`` for all chunks when they are evenly spaced in the band, else one
    ``(n_lengths, 1, ...)`` view per chunk.
    """
    n_lengths, _, width = scores.shape
    length_stride, row_stride, col_stride = scores.strides
    window_strides = (row_stride - skew * col_stride, col_stride)
    base = row_offset * width + col_offset
    chunk_steps = np.diff(base)
    window_shape = (query_size, reference_size)
    flat = scores.reshape(-1)
    if chunk_steps.size == 0 or np.all(chunk_steps == chunk_steps[0]):
        chunk_stride = int(chunk_steps[0]) * col_stride if chunk_steps.size else 0
        yield (
            slice(None),
            as_strided(
                flat[base[0] :],
                shape=(n_lengths, len(base), *window_shape),
                strides=(length_stride, chunk_stride, *window_strides),
                writeable=False,
            ),
        )
        return
    for chunk, start in enumerate(base):
        yield (
            slice(chunk, chunk + 1),
            as_strided(
                flat[start:],
                shape=(n_lengths, 1, *window_shape),
                strides=(length_stride, 0, *window_strides),
                writeable=False,
            ),
        )


def best_and_strength(scores, exclusion):
    """Best candidate of each row of ``scores`` (ties to the smallest index), its score, and
    its score minus the best score farther than ``exclusion`` candidates from it (its
    hypothesis strength; ``+inf`` where every candidate lies that close), in float32.

    ``scores`` is a 2-D float32 array of candidate rows; it may be overwritten.
    """
    n_rows, n_candidates = scores.shape
    chosen = scores.argmax(axis=-1)
    starts = np.arange(n_rows) * n_candidates
    flat = scores.reshape(-1)
    best_score = flat[starts + chosen]
    # No candidate is farther than n_candidates - 1 from the best: a wider zone means the
    # same, and must not size the mask below (exclusion=50000 asked for gigabytes).
    exclusion = min(int(exclusion), n_candidates - 1)
    if 2 * exclusion + 1 <= n_candidates // 4:
        # Mask around each best candidate by flat indexing (several times faster than
        # put_along_axis), for zones much narrower than the row.
        near = np.arange(-exclusion, exclusion + 1)
        flat[(starts[:, None] + np.clip(chosen[:, None] + near, 0, n_candidates - 1))] = -np.inf
        rival = scores.max(axis=-1)
    else:
        # Wide zones: compare the columns with the zone's ends instead, one bool per score.
        columns = np.arange(n_candidates)
        far = (columns < (chosen - exclusion)[:, None]) | (columns > (chosen + exclusion)[:, None])
        rival = scores.max(axis=-1, where=far, initial=-np.inf)
    return chosen, best_score, best_score - rival


def _best_and_strength(windows, exclusion):
    """:func:`best_and_strength` of every window, one length at a time: its windows are copied
    once, contiguous and small enough to stay in cache."""
    n_lengths, n_chunks, query_size, n_candidates = windows.shape
    best = np.empty(windows.shape[:-1], dtype=np.intp)
    strength = np.empty(windows.shape[:-1], dtype=np.float32)
    for index in range(n_lengths):
        others = np.array(windows[index]).reshape(-1, n_candidates)
        chosen, _, gap = best_and_strength(others, exclusion)
        best[index] = chosen.reshape(n_chunks, query_size)
        strength[index] = gap.reshape(n_chunks, query_size)
    return best, strength


def window_pairs(row_offset, col_offset, query_size, skew):
    """Each window's band row and first column, for query ``a`` of chunk ``c`` at index
    ``c * query_size + a``."""
    queries = np.arange(query_size)
    rows = (row_offset[:, None] + queries).ravel()
    starts = (col_offset[:, None] - skew * queries).ravel()
    return rows, starts


def running_count(truth):
    """``count[:, x]``: the True cells of each row before column ``x``; with the True cells'
    rows and columns, as :func:`window_ranks` takes them."""
    count = np.zeros((len(truth), truth.shape[1] + 1), dtype=np.int32)
    np.cumsum(truth, axis=1, out=count[:, 1:])
    return count, np.nonzero(truth)


def window_ranks(values, truth, counted, rows, starts, size):
    """1 + the window's candidates scoring strictly higher than its best correct one, 0
    where the window holds none, for windows of ``size`` columns of rows of ``values``.

    Where the window holds every correct candidate of its row, its best correct score is the
    row's, and the count is a difference of running counts along the row; the few windows
    that cut a row's correct candidates are counted directly. ``counted`` is
    :func:`running_count` of ``truth``.
    """
    truth_count, (truth_rows, truth_columns) = counted
    best_correct = np.full(len(values), -np.inf, dtype=values.dtype)
    np.maximum.at(best_correct, truth_rows, values[truth_rows, truth_columns])
    above = np.zeros((len(values), values.shape[1] + 1), dtype=np.int32)
    np.cumsum(values > best_correct[:, None], axis=1, out=above[:, 1:])
    stops = starts + size
    inside = truth_count[rows, stops] - truth_count[rows, starts]
    whole = inside == truth_count[rows, -1]
    rank = np.where(inside > 0, 1 + above[rows, stops] - above[rows, starts], 0)
    cut = np.flatnonzero((inside > 0) & ~whole)
    if cut.size:
        columns = starts[cut, None] + np.arange(size)
        window = values[rows[cut, None], columns]
        good = truth[rows[cut, None], columns]
        threshold = np.where(good, window, -np.inf).max(axis=1)
        rank[cut] = 1 + (window > threshold[:, None]).sum(axis=1)
    return rank.astype(np.int32)


def window_best(
    scores, row_offset, col_offset, query_size, reference_size, exclusion=None, truth=None, skew=1
):
    """Best candidate ``t`` of each chunk's reference window, for each length and query.

    Ties go to the smallest ``t``. Returns an int array of shape ``(n_lengths, n_chunks,
    query_size)`` and, when ``exclusion`` is an int, the float32 hypothesis strength of
    each best candidate (see :func:`best_and_strength`) and, when ``truth`` (the band's
    ground truth, as the scores' rows and columns) is given too, the int32 rank of each
    query's best correct candidate (:func:`window_ranks`).
    """
    n_chunks = len(row_offset)
    shape = (scores.shape[0], n_chunks, query_size)
    best = np.empty(shape, dtype=np.intp)
    strength = None if exclusion is None else np.empty(shape, dtype=np.float32)
    for chunks, windows in _candidate_windows(
        scores, row_offset, col_offset, query_size, reference_size, skew
    ):
        if exclusion is None:
            best[:, chunks] = windows.argmax(axis=-1)
        else:
            best[:, chunks], strength[:, chunks] = _best_and_strength(windows, exclusion)
    rank = None
    if truth is not None:
        rows, starts = window_pairs(row_offset, col_offset, query_size, skew)
        count = running_count(truth)
        rank = np.stack(
            [window_ranks(values, truth, count, rows, starts, reference_size) for values in scores]
        ).reshape(shape)
    return best, strength, rank


def ground_truth_band(ground_truth, lo, hi, d0, width, skew=1):
    """Ground truth in band coordinates: ``G[a, t] = ground_truth[lo + a, skew * (lo + a) + d0
    + t]``."""
    rows = ground_truth[lo:hi]
    row_of_entry = np.repeat(np.arange(hi - lo), np.diff(rows.indptr))
    column = rows.indices - skew * (row_of_entry + lo) - d0
    inside = (column >= 0) & (column < width)
    band = np.zeros((hi - lo, width), dtype=bool)
    band[row_of_entry[inside], column[inside]] = True
    return band


def plan_blocks(
    query_start, reference_start, query_size, reference_size, max_chunks, max_width, max_rows
):
    """Split chunks (sorted by query start) into runs whose band stays small.

    A run grows while it holds at most ``max_chunks`` chunks and its band, which spans the
    diagonals ``min(r - s) - (query_size - 1) .. max(r - s) + reference_size - 1``, is at most
    ``max_width`` wide (the band drifts when reference and query are sampled at different rates).
    A chunk whose own candidates exceed the budget (a window as large as the traverse: a
    global search) is cut into runs of ``max_rows`` of its queries, so that memory is bounded
    by a block, whatever the window. Yields ``(first, stop, a0, a1)``: the chunks ``first ..
    stop - 1`` and their queries ``a0 .. a1 - 1``.
    """
    lag = reference_start - query_start
    if max_rows < query_size and max_chunks <= 1:
        for chunk in range(len(lag)):
            for a0 in range(0, query_size, max_rows):
                yield chunk, chunk + 1, a0, min(a0 + max_rows, query_size)
        return
    first = 0
    while first < len(lag):
        stop = first + 1
        low = high = lag[first]
        while stop < len(lag) and stop - first < max_chunks:
            low, high = min(low, lag[stop]), max(high, lag[stop])
            if high - low + query_size + reference_size - 1 > max_width:
                break
            stop += 1
        yield first, stop, 0, query_size
        first = stop
