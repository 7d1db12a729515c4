"""The rules of the sequence-length grid as kernels, each written once: callers validate.

A recall table ``Y`` has one row per chunk and one column per grid length; per-query outcomes
``correct`` add the queries of each chunk as a middle axis; ``lengths`` is a checked grid
(strictly increasing int64) and ``columns`` are columns of it. From them: the column a chunk
requires, snapping a raw length to the grid, a chunk's recall under per-chunk or per-query
lengths, the share of chunks meeting the target (Sects %), the operating curve of fixed
lengths with its interpolation at a median length and a method's margin above it, the
trade-off of a grid offset added to per-chunk lengths, and the cheapest setting whose
Sects % (or its lower bound, see ``model/_coverage.py``) reaches a coverage.

Nothing here checks its arguments: the public functions of :mod:`._grid`, the estimators and
the protocol validate theirs, then call these.
"""

import numpy as np


def required_columns(recall, target_recall):
    """Column of each row's required length (see :func:`~skvprseq.required_lengths`)."""
    meets = recall >= target_recall
    # argmax returns the first maximum: the shortest length that meets the target, or
    # (where none does) the shortest length with the best recall.
    return np.where(meets.any(axis=-1), meets.argmax(axis=-1), recall.argmax(axis=-1))


def snap(raw, lengths):
    """Nearest grid length of each raw length, ties to the longer (see
    :func:`~skvprseq.snap_to_grid`)."""
    if len(lengths) == 1:
        return np.full(np.shape(raw), lengths[0], dtype=np.int64)
    upper = np.clip(np.searchsorted(lengths, raw), 1, len(lengths) - 1)
    shorter, longer = lengths[upper - 1], lengths[upper]
    return np.where(raw - shorter < longer - raw, shorter, longer)


def recall_at(outcomes, columns):
    """Recall of each chunk at its grid columns.

    ``outcomes`` is a recall table ``(n_chunks, n_lengths)`` with one column per chunk, or
    per-query outcomes ``correct`` ``(n_chunks, query_size, n_lengths)`` with one column per
    chunk (every query uses it) or per query ``(n_chunks, query_size)``.
    """
    if outcomes.ndim == 2:
        return outcomes[np.arange(outcomes.shape[0]), columns]
    columns = np.broadcast_to(columns.reshape(columns.shape[0], -1), outcomes.shape[:2])
    return per_query_recall(outcomes, columns)


def sects_percent(outcomes, columns, target_recall):
    """Percentage of chunks whose recall at their columns meets the target (Sects %)."""
    return 100.0 * float((recall_at(outcomes, columns) >= target_recall).mean())


def recall_table(outcomes):
    """The ``(n_chunks, n_lengths)`` recall table of a recall table or per-query outcomes."""
    return outcomes if outcomes.ndim == 2 else outcomes.mean(axis=1)


def operating_curve(outcomes, target_recall):
    """Sects % of every fixed length: the share of chunks meeting the target, per column."""
    return 100.0 * (recall_table(outcomes) >= target_recall).mean(axis=0)


def curve_at(curve, lengths, length):
    """The operating curve linearly interpolated at ``length`` (flat beyond the grid)."""
    return float(np.interp(length, lengths, curve))


def margin_above_curve(sects, curve, lengths, length):
    """Points by which ``sects`` lies above the operating curve at ``length``.

    Above 0, a better trade-off between meeting the target and sequence length than any
    fixed length offers. ``sects`` and ``length`` broadcast (one per candidate setting);
    scalars give a float.
    """
    margin = np.subtract(sects, np.interp(length, lengths, curve))
    return float(margin) if margin.ndim == 0 else margin


def shifted_columns(columns, offset, n_lengths):
    """Grid columns moved by ``offset`` columns, clipped to the grid."""
    return np.clip(columns + offset, 0, n_lengths - 1)


def offset_outcomes(outcomes, columns, lengths, target_recall):
    """Every grid offset added to per-chunk columns, and what it gives each chunk.

    The offsets run from ``-(n_lengths - 1)`` (every chunk at the shortest length) to
    ``n_lengths - 1`` (every chunk at the longest). Returns ``(offsets, met, chosen)``:
    per offset (rows) and chunk (columns), whether the chunk meets the target and the
    length it uses.
    """
    n_lengths = len(lengths)
    offsets = np.arange(-(n_lengths - 1), n_lengths)
    shifted = shifted_columns(columns[None], offsets[:, None], n_lengths)
    met = np.array([recall_at(outcomes, part) >= target_recall for part in shifted])
    return offsets, met, lengths[shifted]


def offset_trade_off(outcomes, columns, lengths, target_recall):
    """Every grid offset added to per-chunk columns (see :func:`offset_outcomes`), and its
    ``(offsets, sects, median, mean)``: the Sects % and the median and mean length."""
    offsets, met, chosen = offset_outcomes(outcomes, columns, lengths, target_recall)
    return offsets, 100.0 * met.mean(axis=1), np.median(chosen, axis=1), chosen.mean(axis=1)


def per_query_recall(correct, columns):
    """Recall of each chunk when each query uses its own grid column.

    ``correct`` is ``(n_chunks, query_size, n_lengths)``, ``columns`` ``(n_chunks,
    query_size)``: the mean over a chunk's queries of ``correct`` at their own length.
    """
    return np.take_along_axis(correct, columns[..., None], axis=-1)[..., 0].mean(axis=1)


def cheapest_reaching(sects, cost, coverage):
    """Index of the cheapest setting whose Sects % reaches ``100 * coverage``.

    ``sects`` (a Sects % or a lower bound of it) and ``cost`` hold one value per candidate
    setting (the cost is the mean length it uses). Ties in cost go to the higher Sects %,
    then to the first. Where no setting reaches the coverage, the one with the highest
    Sects % (ties: the cheapest) and ``False`` are returned; otherwise ``True``.
    """
    sects, cost = np.asarray(sects, dtype=np.float64), np.asarray(cost, dtype=np.float64)
    # A float32 mean can land a hair below a share it equals exactly (e.g. 80 % of 5 chunks).
    reaching = sects >= 100.0 * coverage - 1e-9
    if not reaching.any():
        return int(np.lexsort((cost, -sects))[0]), False
    candidates = np.flatnonzero(reaching)
    return int(candidates[np.lexsort((-sects[candidates], cost[candidates]))[0]]), True
