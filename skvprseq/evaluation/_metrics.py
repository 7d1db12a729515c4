"""Sects%, the median length, their scorers and the refit rule that trades one against the other.

``sects_score`` is a rule of the length grid, written in :mod:`skvprseq.engine._grid`; it is
re-exported here, beside its scorers.
"""

from collections.abc import Mapping

import numpy as np

from .._compat import HasMethods, validate_params
from .._constraints import LENGTHS, TARGET_RECALL
from .._validation import check_lengths
from ..engine._grid import check_predictions, grid_columns, sects_score
from ..engine._grid_rules import margin_above_curve, operating_curve, sects_percent
from ..model._tree import grid_settings

# A scorer's arguments. X is whatever the estimator's predict takes, so only the estimator
# checks it. The scorers validate without skipping the checks of what they call: the
# target_recall and lengths they pass on are read from the estimator, not validated here.
_SCORER = {"estimator": [HasMethods("predict")], "X": "no_validation", "Y": ["array-like"]}


@validate_params(
    {
        "Y": ["array-like"],
        "predicted_lengths": ["array-like"],
        "lengths": LENGTHS,
        "target_recall": [TARGET_RECALL],
    },
    prefer_skip_nested_validation=True,
)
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
    Y : array-like of shape (n_chunks, n_lengths) or (n_chunks, query_size, n_lengths)
        Recall table, or per-query outcomes, as for :func:`sects_score`.
    predicted_lengths : array-like of shape (n_chunks,) or (n_chunks, query_size)
        One sequence length per chunk (or per query), each one of ``lengths``; the median
        is over all of them.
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
    Y, columns, lengths, target_recall = check_predictions(
        Y, predicted_lengths, lengths, target_recall
    )
    curve = operating_curve(Y, target_recall)
    median = float(np.median(lengths[columns]))
    return margin_above_curve(sects_percent(Y, columns, target_recall), curve, lengths, median)


@validate_params(_SCORER, prefer_skip_nested_validation=False)
def sects_scorer(estimator, X, Y):
    """Scorer: Sects% of ``estimator.predict(X)`` on the recall table ``Y``.

    ``target_recall`` and ``lengths`` are read from the estimator: a
    :class:`SeqLengthModulator` or :class:`FixedSeqLength`, or a search or pipeline wrapping
    one (through ``best_estimator_``, ``estimator`` or the last pipeline step). Pass it as
    ``scoring=sects_scorer`` or in a ``scoring`` dict.

    Parameters
    ----------
    estimator : fitted estimator
        A :class:`SeqLengthModulator` or :class:`FixedSeqLength`, or a search or pipeline
        wrapping one.
    X : chunk windows
        Whatever ``estimator.predict`` accepts.
    Y : array-like of shape (n_chunks, n_lengths)
        Recall table of the chunks of ``X``.

    Returns
    -------
    score : float
        Sects%, higher is better.
    """
    target_recall, lengths = grid_settings(estimator)
    return sects_score(Y, estimator.predict(X), lengths=lengths, target_recall=target_recall)


@validate_params({**_SCORER, "Y": "no_validation"}, prefer_skip_nested_validation=False)
def neg_median_length_scorer(estimator, X, Y):
    """Scorer: minus the median sequence length ``estimator`` predicts for ``X`` (the paper's Len).

    Negated so that higher is better, as scikit-learn's scorers are. ``Y`` is not used
    beyond the signature; the predictions are checked to lie on the estimator's grid.

    Parameters
    ----------
    estimator : fitted estimator
        As for :func:`sects_scorer`.
    X : chunk windows
        Whatever ``estimator.predict`` accepts.
    Y : ignored
        Not used, present for the scorer signature.

    Returns
    -------
    score : float
        ``-median(estimator.predict(X))``.
    """
    _, lengths = grid_settings(estimator)
    predicted = np.asarray(estimator.predict(X))
    grid_columns(predicted, check_lengths(lengths))
    return -float(np.median(predicted))


@validate_params(_SCORER, prefer_skip_nested_validation=False)
def operating_margin_scorer(estimator, X, Y):
    """Scorer: :func:`operating_margin_score` of ``estimator.predict(X)`` on ``Y``.

    Reads ``target_recall`` and ``lengths`` from the estimator, as :func:`sects_scorer` does.

    Parameters
    ----------
    estimator : fitted estimator
        As for :func:`sects_scorer`.
    X : chunk windows
        Whatever ``estimator.predict`` accepts.
    Y : array-like of shape (n_chunks, n_lengths)
        Recall table of the chunks of ``X``.

    Returns
    -------
    margin : float
        Percentage points above the operating curve, higher is better.
    """
    target_recall, lengths = grid_settings(estimator)
    return operating_margin_score(
        Y, estimator.predict(X), lengths=lengths, target_recall=target_recall
    )


@validate_params({"cv_results": [Mapping]}, prefer_skip_nested_validation=True)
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
