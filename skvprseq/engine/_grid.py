"""The rules of the sequence-length grid, each written once.

A recall table ``Y`` has one row per chunk and one column per grid length; per-query outcomes
``correct`` add the queries of each chunk as a middle axis. Everything that turns them into
lengths or percentages lives here: the length a chunk requires, snapping a raw length to the
grid, the column of a grid length, a chunk's recall under per-chunk or per-query lengths, the
share of chunks meeting the target (Sects %), the operating curve of fixed lengths with its
interpolation at a median length and a method's margin above it, the trade-off of a grid offset
added to per-chunk lengths, and the cheapest setting whose Sects % (or its lower bound, see
``model/_coverage.py``) reaches a coverage.

The public functions validate their arguments; the ones starting with an underscore are the
kernels, for callers that have validated theirs.
"""

import numpy as np

from .._compat import validate_params
from .._constraints import LENGTHS, TARGET_RECALL
from .._validation import check_lengths, check_outcomes, check_recall_table

DEFAULT_LENGTHS = tuple(range(1, 22, 2))


def _required_columns(recall, target_recall):
    """Column of each row's required length (see :func:`required_lengths`)."""
    meets = recall >= target_recall
    # argmax returns the first maximum: the shortest length that meets the target, or
    # (where none does) the shortest length with the best recall.
    return np.where(meets.any(axis=-1), meets.argmax(axis=-1), recall.argmax(axis=-1))


@validate_params(
    {"recall": ["array-like"], "lengths": LENGTHS, "target_recall": [TARGET_RECALL]},
    prefer_skip_nested_validation=True,
)
def required_lengths(recall, lengths, *, target_recall):
    """The sequence length each chunk needs to reach ``target_recall``.

    The smallest length whose recall meets the target; where no length meets it, the
    length with the highest recall (ties go to the shorter one). This is the paper's rule
    (Sect. III-B); the authors' notebooks instead pick the length whose recall is closest
    above the target.

    Parameters
    ----------
    recall : array-like of shape (n_chunks, n_lengths)
        Recall@1 of each chunk (rows) at each length (columns).
    lengths : array-like of int, shape (n_lengths,)
        The lengths of the columns, strictly increasing.
    target_recall : float
        Target Recall@1, in (0, 1].

    Returns
    -------
    required : ndarray of int64, shape (n_chunks,)

    Examples
    --------
    >>> from skvprseq import required_lengths
    >>> recall = [[0.2, 0.6, 0.9], [0.1, 0.3, 0.2]]
    >>> required_lengths(recall, [1, 3, 5], target_recall=0.5).tolist()
    [3, 3]
    """
    lengths = check_lengths(lengths)
    recall = check_recall_table(recall, lengths, name="recall")
    return lengths[_required_columns(recall, float(target_recall))]


def _snap(raw, lengths):
    """Nearest grid length of each raw length, ties to the longer (see :func:`snap_to_grid`)."""
    if len(lengths) == 1:
        return np.full(np.shape(raw), lengths[0], dtype=np.int64)
    upper = np.clip(np.searchsorted(lengths, raw), 1, len(lengths) - 1)
    shorter, longer = lengths[upper - 1], lengths[upper]
    return np.where(raw - shorter < longer - raw, shorter, longer)


@validate_params(
    {"raw_lengths": ["array-like"], "lengths": LENGTHS},
    prefer_skip_nested_validation=True,
)
def snap_to_grid(raw_lengths, lengths):
    """Map raw lengths to the nearest length of the grid, ties to the longer one.

    Over-predicting a length costs a little latency, under-predicting it misses the target,
    so a raw length halfway between two grid lengths goes up. On the default odd grid this
    is the paper's rounding to odd lengths.

    Parameters
    ----------
    raw_lengths : array-like of shape (n_chunks,)
    lengths : array-like of int, strictly increasing

    Returns
    -------
    snapped : ndarray of int64, shape (n_chunks,)

    Examples
    --------
    >>> from skvprseq import snap_to_grid
    >>> snap_to_grid([0.2, 3.9, 4.0, 8.7, 30.0], [1, 3, 5, 7, 9]).tolist()
    [1, 3, 5, 9, 9]
    """
    lengths = check_lengths(lengths)
    try:
        raw = np.asarray(raw_lengths)
    except (TypeError, ValueError) as error:
        raise ValueError(f"raw_lengths must be a 1-D array of numbers: {error}") from error
    if raw.dtype.kind not in "biuf":
        raise TypeError(f"raw_lengths must hold numbers, got an array of dtype {raw.dtype}")
    raw = raw.astype(np.float64)
    if raw.ndim == 2 and raw.shape[1] == 1:
        raw = raw[:, 0]
    if raw.ndim != 1:
        raise ValueError(f"raw_lengths must be 1-D, got shape {raw.shape}")
    if not np.isfinite(raw).all():
        raise ValueError("raw_lengths must be finite: the estimator predicted NaN or inf")
    return _snap(raw, lengths)


def grid_columns(values, lengths, *, name="predicted_lengths"):
    """Column of ``lengths`` of each value; ValueError naming ``name`` for values off the grid.

    ``lengths`` must be validated (strictly increasing int64).
    """
    values = np.asarray(values)
    if values.dtype.kind not in "biuf":
        raise TypeError(f"{name} must hold numbers, got an array of dtype {values.dtype}")
    columns = np.clip(np.searchsorted(lengths, values), 0, len(lengths) - 1)
    off_grid = lengths[columns] != values
    if off_grid.any():
        raise ValueError(
            f"{name} must be lengths of the grid {lengths.tolist()}, got "
            f"{np.unique(values[off_grid])[:5].tolist()}"
        )
    return columns


def _recall_at(outcomes, columns):
    """Recall of each chunk at its grid columns.

    ``outcomes`` is a recall table ``(n_chunks, n_lengths)`` with one column per chunk, or
    per-query outcomes ``correct`` ``(n_chunks, query_size, n_lengths)`` with one column per
    chunk (every query uses it) or per query ``(n_chunks, query_size)``.
    """
    if outcomes.ndim == 2:
        return outcomes[np.arange(outcomes.shape[0]), columns]
    columns = np.broadcast_to(columns.reshape(columns.shape[0], -1), outcomes.shape[:2])
    return _per_query_recall(outcomes, columns)


def _sects(outcomes, columns, target_recall):
    """Percentage of chunks whose recall at their columns meets the target (Sects %)."""
    return 100.0 * float((_recall_at(outcomes, columns) >= target_recall).mean())


def check_predictions(Y, predicted_lengths, lengths, target_recall):
    """The checked ``(Y, columns of the predicted lengths, lengths, target_recall)``.

    ``Y`` is a recall table or per-query outcomes; ``predicted_lengths`` holds one grid
    length per chunk of ``Y``, or (with per-query outcomes) one per query. ``target_recall``
    must be validated (:data:`~skvprseq._constraints.TARGET_RECALL`).
    """
    lengths = check_lengths(lengths)
    Y = check_outcomes(Y, lengths, name="Y")
    target_recall = float(target_recall)
    if Y.shape[0] == 0:
        raise ValueError("Y must hold at least one chunk, got 0 rows")
    predicted = np.asarray(predicted_lengths)
    shapes = [(Y.shape[0],)] + ([Y.shape[:2]] if Y.ndim == 3 else [])
    if predicted.shape not in shapes:
        expected = " or ".join(str(shape) for shape in shapes)
        raise ValueError(
            f"predicted_lengths must have shape {expected} (one length per chunk of Y"
            f"{', or per query' if Y.ndim == 3 else ''}), got shape {predicted.shape}"
        )
    return Y, grid_columns(predicted, lengths), lengths, target_recall


@validate_params(
    {
        "Y": ["array-like"],
        "predicted_lengths": ["array-like"],
        "lengths": LENGTHS,
        "target_recall": [TARGET_RECALL],
    },
    prefer_skip_nested_validation=True,
)
def sects_score(Y, predicted_lengths, *, lengths, target_recall):
    """Percentage of chunks whose Recall@1 at the predicted length meets the target (Sects%).

    ``100 * mean_c [Y[c, column of predicted_lengths[c]] >= target_recall]``, the paper's
    headline metric (Sect. IV-C). With per-query outcomes and per-query lengths, a chunk's
    recall is the mean over its queries of ``Y[c, q, column of predicted_lengths[c, q]]``.

    Parameters
    ----------
    Y : array-like of shape (n_chunks, n_lengths) or (n_chunks, query_size, n_lengths)
        Recall table: Recall@1 of each chunk at each length of ``lengths``; or per-query
        outcomes (boolean): whether each query is matched correctly at each length
        (``SweepResult.correct``).
    predicted_lengths : array-like of shape (n_chunks,) or (n_chunks, query_size)
        One sequence length per chunk, each one of ``lengths``; with per-query outcomes,
        also one per query.
    lengths : array-like of int, shape (n_lengths,)
        The lengths of the columns of ``Y``, strictly increasing.
    target_recall : float
        Target Recall@1, in (0, 1].

    Returns
    -------
    score : float
        Sects%, between 0 and 100.

    Examples
    --------
    >>> from skvprseq import sects_score
    >>> Y = [[0.2, 0.6, 0.9], [0.1, 0.3, 0.4]]
    >>> sects_score(Y, [3, 5], lengths=[1, 3, 5], target_recall=0.5)
    50.0
    """
    Y, columns, _, target_recall = check_predictions(Y, predicted_lengths, lengths, target_recall)
    return _sects(Y, columns, target_recall)


def _recall_table(outcomes):
    """The ``(n_chunks, n_lengths)`` recall table of a recall table or per-query outcomes."""
    return outcomes if outcomes.ndim == 2 else outcomes.mean(axis=1)


def _operating_curve(outcomes, target_recall):
    """Sects % of every fixed length: the share of chunks meeting the target, per column."""
    return 100.0 * (_recall_table(outcomes) >= target_recall).mean(axis=0)


def _envelope(curve):
    """The running maximum of an operating curve along the grid: at each length, the best
    Sects % of the fixed lengths no longer than it. Real curves are not monotone (88.6 % at
    13, 77.3 % at 15), and a rule using 15 frames must beat the 13 it could have used."""
    return np.maximum.accumulate(np.asarray(curve, dtype=np.float64), axis=-1)


def _curve_at(curve, lengths, length):
    """The envelope of the operating curve (:func:`_envelope`) linearly interpolated at
    ``length`` (flat beyond the grid)."""
    return float(np.interp(length, lengths, _envelope(curve)))


def _margin(sects, curve, lengths, length):
    """Points by which ``sects`` lies above the envelope of the operating curve at ``length``
    (the running maximum of the curve, interpolated linearly between grid lengths).

    Above 0, a better trade-off between meeting the target and sequence length than any
    fixed length no longer than ``length`` offers. ``sects`` and ``length`` broadcast (one
    per candidate setting); scalars give a float.
    """
    margin = np.subtract(sects, np.interp(length, lengths, _envelope(curve)))
    return float(margin) if margin.ndim == 0 else margin


def _shifted(columns, offset, n_lengths):
    """Grid columns moved by ``offset`` columns, clipped to the grid."""
    return np.clip(columns + offset, 0, n_lengths - 1)


def _offset_outcomes(outcomes, columns, lengths, target_recall):
    """Every grid offset added to per-chunk columns, and what it gives each chunk.

    The offsets run from ``-(n_lengths - 1)`` (every chunk at the shortest length) to
    ``n_lengths - 1`` (every chunk at the longest). Returns ``(offsets, met, chosen)``:
    per offset (rows) and chunk (columns), whether the chunk meets the target and the
    length it uses.
    """
    n_lengths = len(lengths)
    offsets = np.arange(-(n_lengths - 1), n_lengths)
    shifted = _shifted(columns[None], offsets[:, None], n_lengths)
    met = np.array([_recall_at(outcomes, part) >= target_recall for part in shifted])
    return offsets, met, lengths[shifted]


def _offset_trade_off(outcomes, columns, lengths, target_recall):
    """Every grid offset added to per-chunk columns (see :func:`_offset_outcomes`), and its
    ``(offsets, sects, median, mean)``: the Sects % and the median and mean length."""
    offsets, met, chosen = _offset_outcomes(outcomes, columns, lengths, target_recall)
    return offsets, 100.0 * met.mean(axis=1), np.median(chosen, axis=1), chosen.mean(axis=1)


def _per_query_recall(correct, columns):
    """Recall of each chunk when each query uses its own grid column.

    ``correct`` is ``(n_chunks, query_size, n_lengths)``, ``columns`` ``(n_chunks,
    query_size)``: the mean over a chunk's queries of ``correct`` at their own length.
    """
    return np.take_along_axis(correct, columns[..., None], axis=-1)[..., 0].mean(axis=1)


def _cheapest_reaching(sects, cost, coverage):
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
