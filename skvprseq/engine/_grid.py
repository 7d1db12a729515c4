"""The rules of the sequence-length grid, each written once.

A recall table ``Y`` has one row per chunk and one column per grid length. Everything that
turns it into lengths or percentages lives here: the length a chunk requires, snapping a raw
length to the grid, the column of a grid length, the share of chunks meeting the target, and
the operating curve of fixed lengths with its interpolation at a median length.

The public functions validate their arguments; the ones starting with an underscore are the
kernels, for callers that have validated theirs.
"""

import numpy as np

from .._validation import check_lengths, check_recall_table, check_target_recall

DEFAULT_LENGTHS = tuple(range(1, 22, 2))


def _required_columns(recall, target_recall):
    """Column of each row's required length (see :func:`required_lengths`)."""
    meets = recall >= target_recall
    # argmax returns the first maximum: the shortest length that meets the target, or
    # (where none does) the shortest length with the best recall.
    return np.where(meets.any(axis=-1), meets.argmax(axis=-1), recall.argmax(axis=-1))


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
    return lengths[_required_columns(recall, check_target_recall(target_recall))]


def _snap(raw, lengths):
    """Nearest grid length of each raw length, ties to the longer (see :func:`snap_to_grid`)."""
    if len(lengths) == 1:
        return np.full(np.shape(raw), lengths[0], dtype=np.int64)
    upper = np.clip(np.searchsorted(lengths, raw), 1, len(lengths) - 1)
    shorter, longer = lengths[upper - 1], lengths[upper]
    return np.where(raw - shorter < longer - raw, shorter, longer)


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
    raw = np.asarray(raw_lengths)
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


def _sects(recall, columns, target_recall):
    """Percentage of rows of ``recall`` whose value in their column meets the target."""
    meets = recall[np.arange(recall.shape[0]), columns] >= target_recall
    return 100.0 * float(meets.mean())


def _operating_curve(recall, target_recall):
    """Sects % of every fixed length: the share of chunks meeting the target, per column."""
    return 100.0 * (recall >= target_recall).mean(axis=0)


def _curve_at(curve, lengths, length):
    """The operating curve linearly interpolated at ``length`` (flat beyond the grid)."""
    return float(np.interp(length, lengths, curve))
