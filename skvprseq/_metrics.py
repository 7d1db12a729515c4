"""Sects%, the median length, their scorers and the refit rule that trades one against the other."""

import numpy as np

from ._validation import check_lengths, check_recall_table, check_target_recall


def _grid_columns(predicted_lengths, lengths, n_chunks=None):
    """Column of ``lengths`` of each predicted length; ValueError for lengths off the grid."""
    predicted = np.asarray(predicted_lengths)
    if predicted.dtype.kind not in "fiu":
        raise TypeError(
            f"predicted_lengths must hold numbers, got an array of dtype {predicted.dtype}"
        )
    if predicted.ndim != 1 or (n_chunks is not None and predicted.shape[0] != n_chunks):
        expected = "(n_chunks,)"
        if n_chunks is not None:
            expected = f"({n_chunks},), one length per chunk of Y"
        raise ValueError(
            f"predicted_lengths must have shape {expected}, got shape {predicted.shape}"
        )
    columns = np.clip(np.searchsorted(lengths, predicted), 0, len(lengths) - 1)
    off_grid = lengths[columns] != predicted
    if off_grid.any():
        raise ValueError(
            f"predicted_lengths must be lengths of the grid {lengths.tolist()}, got "
            f"{np.unique(predicted[off_grid])[:5].tolist()}"
        )
    return columns


def sects_score(Y, predicted_lengths, *, lengths, target_recall):
    """Percentage of chunks whose Recall@1 at the predicted length meets the target (Sects%).

    ``100 * mean_c [Y[c, column of predicted_lengths[c]] >= target_recall]``, the paper's
    headline metric (Sect. IV-C).

    Parameters
    ----------
    Y : array-like of shape (n_chunks, n_lengths)
        Recall table: Recall@1 of each chunk at each length of ``lengths``.
    predicted_lengths : array-like of shape (n_chunks,)
        One sequence length per chunk, each one of ``lengths``.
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
    lengths = check_lengths(lengths)
    Y = check_recall_table(Y, lengths, name="Y")
    target_recall = check_target_recall(target_recall)
    if Y.shape[0] == 0:
        raise ValueError("Y must hold at least one chunk, got 0 rows")
    columns = _grid_columns(predicted_lengths, lengths, Y.shape[0])
    meets = Y[np.arange(Y.shape[0]), columns] >= target_recall
    return 100.0 * float(meets.mean())


def operating_margin_score(Y, predicted_lengths, *, lengths, target_recall):
    """How far the predicted lengths lie above the operating curve of fixed lengths, in points.

    The operating curve is the Sects% of every fixed length of ``lengths`` on ``Y``; the
    margin is the Sects% of ``predicted_lengths`` minus that curve linearly interpolated at
    their median length. Positive means a better trade-off between meeting the target and
    sequence length than any fixed length offers (the paper's RobotCar-Dusk figure); a fixed
    length itself scores 0. Unlike Sects%, it does not reward predicting the longest length
    everywhere, which makes it the criterion to tune the loss asymmetry (``gamma``) with.

    Parameters
    ----------
    Y : array-like of shape (n_chunks, n_lengths)
        Recall table: Recall@1 of each chunk at each length of ``lengths``.
    predicted_lengths : array-like of shape (n_chunks,)
        One sequence length per chunk, each one of ``lengths``.
    lengths : array-like of int, shape (n_lengths,)
        The lengths of the columns of ``Y``, strictly increasing.
    target_recall : float
        Target Recall@1, in (0, 1].

    Returns
    -------
    margin : float
        In percentage points, between -100 and 100.

    Examples
    --------
    >>> from skvprseq import operating_margin_score
    >>> Y = [[0.9, 0.9, 0.9], [0.1, 0.2, 0.8], [0.2, 0.6, 0.9], [0.1, 0.3, 0.4]]
    >>> # Fixed lengths 1, 3, 5 meet 0.5 in 25, 50 and 75 % of the chunks; these lengths
    >>> # meet it in 75 % with a median of 2, where the curve is at 37.5 %.
    >>> operating_margin_score(Y, [1, 5, 3, 1], lengths=[1, 3, 5], target_recall=0.5)
    37.5
    """
    sects = sects_score(Y, predicted_lengths, lengths=lengths, target_recall=target_recall)
    lengths = check_lengths(lengths)
    Y = check_recall_table(Y, lengths, name="Y")
    curve = 100.0 * (Y >= target_recall).mean(axis=0)
    return sects - float(np.interp(np.median(predicted_lengths), lengths, curve))


def _settings(estimator):
    """``(target_recall, lengths)`` of a modulator, or of the one a search or pipeline wraps."""
    seen = estimator
    while True:
        if hasattr(seen, "target_recall") and hasattr(seen, "lengths"):
            return seen.target_recall, seen.lengths
        if hasattr(seen, "best_estimator_"):
            seen = seen.best_estimator_
        elif hasattr(seen, "estimator"):
            seen = seen.estimator
        elif hasattr(seen, "steps"):
            seen = seen.steps[-1][1]
        else:
            raise TypeError(
                f"{type(estimator).__name__} has no target_recall and lengths, and wraps no "
                "estimator that has them: score a SeqLengthModulator or a FixedSeqLength, "
                "or a search or pipeline around one"
            )


def sects_scorer(estimator, X, Y):
    """Scorer: Sects% of ``estimator.predict(X)`` on the recall table ``Y``.

    ``target_recall`` and ``lengths`` are read from the estimator: a
    :class:`SeqLengthModulator` or :class:`FixedSeqLength`, or a search or pipeline wrapping
    one (through ``best_estimator_``, ``estimator`` or the last pipeline step). Pass it as
    ``scoring=sects_scorer`` or in a ``scoring`` dict.

    Parameters
    ----------
    estimator : fitted estimator
    X : chunk windows
        Whatever ``estimator.predict`` accepts.
    Y : array-like of shape (n_chunks, n_lengths)
        Recall table of the chunks of ``X``.

    Returns
    -------
    score : float
        Sects%, higher is better.
    """
    target_recall, lengths = _settings(estimator)
    return sects_score(Y, estimator.predict(X), lengths=lengths, target_recall=target_recall)


def neg_median_length_scorer(estimator, X, Y):
    """Scorer: minus the median sequence length ``estimator`` predicts for ``X`` (the paper's Len).

    Negated so that higher is better, as scikit-learn's scorers are. ``Y`` is not used
    beyond the signature; the predictions are checked to lie on the estimator's grid.

    Parameters
    ----------
    estimator : fitted estimator
        As for :func:`sects_scorer`.
    X : chunk windows
    Y : ignored

    Returns
    -------
    score : float
        ``-median(estimator.predict(X))``.
    """
    _, lengths = _settings(estimator)
    lengths = check_lengths(lengths)
    predicted = np.asarray(estimator.predict(X))
    _grid_columns(predicted, lengths)
    return -float(np.median(predicted))


def operating_margin_scorer(estimator, X, Y):
    """Scorer: :func:`operating_margin_score` of ``estimator.predict(X)`` on ``Y``.

    Reads ``target_recall`` and ``lengths`` from the estimator, as :func:`sects_scorer` does.

    Parameters
    ----------
    estimator : fitted estimator
    X : chunk windows
    Y : array-like of shape (n_chunks, n_lengths)
        Recall table of the chunks of ``X``.

    Returns
    -------
    margin : float
        Percentage points above the operating curve, higher is better.
    """
    target_recall, lengths = _settings(estimator)
    return operating_margin_score(
        Y, estimator.predict(X), lengths=lengths, target_recall=target_recall
    )


def most_sects_then_shortest(cv_results):
    """Refit rule: the candidate with the highest mean Sects%, ties to the shortest median length.

    For ``GridSearchCV(..., scoring={"sects": sects_scorer, "median_length":
    neg_median_length_scorer}, refit=most_sects_then_shortest)``. Mean Sects% are tied when
    :func:`numpy.isclose` says so (default tolerances); among them the highest
    ``mean_test_median_length`` (the shortest median length) wins, then the first candidate.
    Candidates whose scores are NaN (failed fits) never win.

    Parameters
    ----------
    cv_results : dict
        ``cv_results_`` of the search, with ``mean_test_sects`` and
        ``mean_test_median_length``.

    Returns
    -------
    best_index : int

    Examples
    --------
    >>> from skvprseq import most_sects_then_shortest
    >>> most_sects_then_shortest(
    ...     {"mean_test_sects": [80.0, 90.0, 90.0], "mean_test_median_length": [-3, -9, -7]}
    ... )
    2
    """
    try:
        sects = np.asarray(cv_results["mean_test_sects"], dtype=np.float64)
        neg_length = np.asarray(cv_results["mean_test_median_length"], dtype=np.float64)
    except KeyError as missing:
        raise KeyError(
            f"cv_results has no {missing}: run the search with scoring={{'sects': "
            "sects_scorer, 'median_length': neg_median_length_scorer}"
        ) from None
    if sects.shape != neg_length.shape or sects.ndim != 1:
        raise ValueError(
            "mean_test_sects and mean_test_median_length must be 1-D and of equal length, "
            f"got shapes {sects.shape} and {neg_length.shape}"
        )
    if not np.isfinite(sects).any():
        raise ValueError("every candidate has a NaN mean_test_sects: all fits failed")
    tied = np.flatnonzero(np.isclose(sects, np.nanmax(sects)))
    tied_lengths = np.where(np.isnan(neg_length[tied]), -np.inf, neg_length[tied])
    return int(tied[np.argmax(tied_lengths)])
