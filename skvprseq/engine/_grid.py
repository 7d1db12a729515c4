"""The public rules of the sequence-length grid: the length a chunk requires, snapping a raw
length to the grid, the column of a grid length and Sects %, each validating its arguments
before it calls its kernel in :mod:`._grid_rules`."""

import numpy as np

from .._compat import validate_params
from .._constraints import LENGTHS, TARGET_RECALL
from .._validation import check_lengths, check_outcomes, check_recall_table
from ._grid_rules import required_columns, sects_percent, snap

DEFAULT_LENGTHS = tuple(range(1, 22, 2))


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
    return lengths[required_columns(recall, float(target_recall))]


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
        The lengths to snap (e.g. a regressor's unrounded predictions).
    lengths : array-like of int, strictly increasing
        The length grid.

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
    return snap(raw, lengths)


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
    return sects_percent(Y, columns, target_recall)
