"""QueryAdaptiveLength: per query, the shortest sequence length whose match is confident enough."""

import copy
from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from .._compat import Interval, StrOptions, _fit_context
from .._constraints import LENGTHS, TARGET_RECALL
from .._validation import (
    check_lengths,
    check_numeric_array,
    check_outcomes,
    check_saved_grid,
    shown,
)
from ..engine._grid import DEFAULT_LENGTHS
from ..engine._grid_rules import (
    margin_above_curve,
    operating_curve,
    per_query_recall,
    sects_percent,
)
from ._coverage import COVERAGE_CONSTRAINTS, calibrate

# Candidate thresholds tried by fit: quantiles of the calibration confidences.
N_CANDIDATES = 256
# Points of margin within which fit prefers the cheaper threshold.
MARGIN_TOLERANCE = 1.0
# Elements of one (thresholds, chunks, queries, lengths) comparison block.
_BLOCK_ELEMENTS = 1 << 24


def _check_confidence(confidence, lengths, name="confidence"):
    confidence = check_numeric_array(confidence, name, ndim=3, finite=False)
    if confidence.shape[2] != len(lengths) or confidence.shape[1] == 0:
        raise ValueError(
            f"{name} must have shape (n_chunks, query_size, {len(lengths)}), one value per "
            f"query and length of {shown(lengths)}, got shape {confidence.shape}"
        )
    if np.isnan(confidence).any() or np.isneginf(confidence).any():
        raise ValueError(f"{name} must not hold NaN or -inf (+inf means unrivalled)")
    return confidence


def _check_frames(frames, confidence, lengths):
    """``frames`` as int64 of the shape of ``confidence``, each in ``1 .. length`` (None: every
    sequence holds its full length)."""
    if frames is None:
        return lengths
    frames = check_numeric_array(frames, "frames", ndim=3)
    if frames.shape != confidence.shape:
        raise ValueError(
            f"frames must have the shape of confidence {confidence.shape}, got {frames.shape}"
        )
    if not np.issubdtype(frames.dtype, np.integer):
        raise TypeError(f"frames must hold integer frame counts, got dtype {frames.dtype}")
    if np.any(frames < 1) or np.any(frames > lengths):
        raise ValueError(
            "frames must count each sequence's frames, from 1 to its length "
            f"({shown(lengths)}); got values from {frames.min()} to {frames.max()}"
        )
    return frames.astype(np.int64, copy=False)


def evidence_of(confidence, frames, evidence):
    """The quantity compared with the threshold: the confidence (``"mean"``), or the
    confidence times the frames the sequence really holds (``"sum"``: the same gap between
    summed scores; fewer frames than the length near the traverse's start, and online after
    a reset).

    ``frames`` broadcasts against ``confidence``: the lengths of its last axis, one length, or
    the frame counts (:attr:`SweepResult.frames`).
    """
    if evidence == "mean":
        return confidence
    return np.multiply(confidence, frames, dtype=np.float64)


def _columns(running_max, thresholds):
    """Grid column of every query for each threshold: the first length whose confidence
    reaches it (``running_max`` is the running maximum over the lengths), else the last.

    Returns an int array of shape ``(n_thresholds, n_chunks, query_size)``.
    """
    n_lengths = running_max.shape[-1]
    below = running_max[None] < thresholds.reshape(-1, 1, 1, 1)
    return np.minimum(below.sum(axis=-1), n_lengths - 1)


def threshold_outcomes(evidence, correct, thresholds, lengths, target_recall):
    """Per threshold and chunk: whether the chunk meets the target and its mean per-query
    length; per threshold, the median per-query length. ``(met, chunk_length, median)``,
    the first two of shape ``(n_thresholds, n_chunks)`` (validated inputs; ``evidence`` as
    :func:`evidence_of` gives it)."""
    running_max = np.maximum.accumulate(evidence, axis=-1)
    per_block = max(1, _BLOCK_ELEMENTS // running_max.size)
    n_thresholds, n_chunks = len(thresholds), len(correct)
    met = np.empty((n_thresholds, n_chunks), dtype=bool)
    chunk_length, median = np.empty((n_thresholds, n_chunks)), np.empty(n_thresholds)
    for start in range(0, n_thresholds, per_block):
        part = slice(start, start + per_block)
        columns = _columns(running_max, thresholds[part])
        chosen = lengths[columns]
        median[part] = np.median(chosen.reshape(len(columns), -1), axis=1)
        chunk_length[part] = chosen.mean(axis=2)
        met[part] = [per_query_recall(correct, block) >= target_recall for block in columns]
    return met, chunk_length, median


def threshold_trade_off(evidence, correct, thresholds, lengths, target_recall):
    """Sects %, median and mean per-query length under each threshold (see
    :func:`threshold_outcomes`)."""
    met, chunk_length, median = threshold_outcomes(
        evidence, correct, thresholds, lengths, target_recall
    )
    # Every chunk holds query_size queries: the mean of the chunks' means is the mean.
    return 100.0 * met.mean(axis=1), median, chunk_length.mean(axis=1)


class QueryAdaptiveLength(BaseEstimator):
    """Per query, the shortest grid length whose hypothesis strength reaches a threshold.

    A query's match at length ``L`` is trusted when its *confidence* (the hypothesis
    strength of :func:`sequence_sweep` with ``per_query=True``: the sequence score of the best
    candidate minus the best score farther than ``exclusion`` frames from it) reaches
    ``threshold_``; the query uses the shortest such length, or the longest where none
    reaches it. This is SeqSLAM's uniqueness test used to stop growing the sequence, as in
    Bruce, Jacobson and Milford, "Look no further" (RA-L 2017). Unlike
    :class:`SeqLengthModulator`, which predicts one length per window from the reference
    appearance before matching, it decides per query from the match itself.

    ``evidence`` says what the threshold bounds. ``"mean"`` (the default) compares the
    confidence itself, a gap between *mean* similarities: a query needs the same gap per frame
    at every length. ``"sum"`` compares the confidence times the length, the gap between
    *summed* similarities: evidence that accumulates over the frames of the sequence, as in a
    sequential test (Wald's), so a longer sequence may stop with a smaller gap per frame. On
    the real Nordland half and the synthetic worlds ``"sum"`` lies further above the fixed
    lengths, at the median and at the mean length (the user guide has the measurements), and
    :func:`paper_protocol` uses it.

    ``fit(confidence, correct)`` chooses ``threshold_`` on calibration chunks: by default
    the one whose Sects % lies furthest above the calibration chunks' operating curve of
    fixed lengths, measured both at its median length (the paper's "Len",
    :func:`operating_margin_score`) and at its mean length (what the sequences cost): the
    largest of the smaller of the two margins (among thresholds within 1 point of the
    largest, the cheapest). Per-query lengths are skewed (many short, a few long), so the
    median alone would favour thresholds that keep most queries at the shortest length
    whatever the recall, and the mean alone sees only the cost. With
    ``coverage``, the cheapest threshold (the lowest mean length) whose lower confidence
    bound of Sects % (at ``confidence_level``, a moving-block bootstrap over blocks of
    ``block_size`` chunks) reaches ``100 * coverage``, as does its Sects % on each of up to 4
    consecutive stretches of the chunks (see :class:`SeqLengthModulator`).

    Parameters
    ----------
    threshold : float or None, default=None
        The evidence that stops the sequence: a confidence in similarity units (e.g. cosine
        similarity), times frames with ``evidence="sum"``; None chooses it in :meth:`fit`.
    target_recall : float, default=0.5
        Recall@1 each chunk should reach, in (0, 1].
    lengths : sequence of int, default=(1, 3, ..., 21)
        The lengths of the last axis of ``confidence`` and ``correct``, increasing.
    coverage : float or None, default=None
        Choose the cheapest threshold whose lower bound of Sects % on the calibration
        chunks is at least ``100 * coverage`` (the "minimum acceptable performance"
        promise), and whose Sects % reaches it on each stretch, instead of the largest
        margin. Where none does, fitting warns that the coverage cannot be promised and
        keeps the safest threshold (the highest of the smaller of the two).
    confidence_level : float or None, default=0.9
        The level of the lower bound, in (0, 1); None compares the Sects % itself with the
        coverage, without stretches (no promise).
    block_size : int, default=1
        Consecutive chunks per block of the bootstrap: ``chunk_gap(chunks) + 1`` for
        overlapping windows; 1 treats the chunks as independent.
    evidence : {"mean", "sum"}, default="mean"
        Compare the threshold with the confidence (``"mean"``) or with the confidence times
        the frames the sequence holds (``"sum"``; see above): its length, except at the
        traverse's start, where :meth:`fit`, :meth:`predict` and :meth:`score` need
        ``frames=sweep.frames`` to know how many frames there were.

    Attributes
    ----------
    threshold_ : float
        The threshold in use.
    lengths_ : ndarray of int64
        The validated ``lengths``.
    calibration_ : dict
        What the choice saw on the calibration chunks: the candidate ``thresholds`` and
        their ``sects``, ``median_length`` and ``mean_length`` (arrays), and whether the
        coverage was ``reached``. Empty when ``threshold`` was given.
    coverage_ : dict or None
        With ``coverage``: what the choice saw, as ``SeqLengthModulator.coverage_``
        (the candidate ``settings`` are the thresholds).

    See Also
    --------
    SeqLengthModulator : The paper's method: one length per window, from its appearance.
    sequence_sweep : ``per_query=True`` gives ``confidence`` and ``correct``.

    Notes
    -----
    The threshold is calibrated on chunks whose windows overlap and are not exchangeable
    with the test chunks, so a coverage promise holds on new chunks only as far as they
    resemble the calibration ones: a route whose test part is harder than its calibration
    part gets less; and chunks no length brings to the target never count, whatever the
    threshold.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import QueryAdaptiveLength
    >>> confidence = np.array([[[0.01, 0.2, 0.3], [0.3, 0.4, 0.5]]])  # 1 chunk, 2 queries
    >>> adaptive = QueryAdaptiveLength(0.1, lengths=[1, 3, 5]).fit(confidence, confidence > 0.1)
    >>> adaptive.predict(confidence)
    array([[3, 1]])

    A gap of 0.5 per frame is never reached; summed over the frames, it is at length 3:

    >>> QueryAdaptiveLength(0.5, lengths=[1, 3, 5]).fit(confidence, confidence > 0).predict(
    ...     confidence)
    array([[5, 5]])
    >>> summed = QueryAdaptiveLength(0.5, lengths=[1, 3, 5], evidence="sum")
    >>> summed.fit(confidence, confidence > 0).predict(confidence)
    array([[3, 3]])
    """

    _parameter_constraints = {
        # inf is a threshold: always the longest length.
        "threshold": [Interval(Real, 0, None, closed="left"), None],
        "target_recall": [TARGET_RECALL],
        "lengths": LENGTHS,
        **COVERAGE_CONSTRAINTS,
        "evidence": [StrOptions({"mean", "sum"})],
    }

    def __init__(
        self,
        threshold=None,
        *,
        target_recall=0.5,
        lengths=DEFAULT_LENGTHS,
        coverage=None,
        confidence_level=0.9,
        block_size=1,
        evidence="mean",
    ):
        self.threshold = threshold
        self.target_recall = target_recall
        self.lengths = lengths
        self.coverage = coverage
        self.confidence_level = confidence_level
        self.block_size = block_size
        self.evidence = evidence

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, confidence, correct, *, frames=None):
        """Choose the threshold on calibration chunks.

        Parameters
        ----------
        confidence : array-like of shape (n_chunks, query_size, n_lengths)
            Hypothesis strength of each query's match at each length
            (``SweepResult.confidence``).
        correct : array-like of bool, same shape
            Whether each of these matches is correct (``SweepResult.correct``).
        frames : array-like of int, same shape, or None
            The query frames each sequence holds (``SweepResult.frames``), for
            ``evidence="sum"``; None: each its full length.

        Returns
        -------
        self : QueryAdaptiveLength
        """
        lengths = check_lengths(self.lengths)
        confidence = _check_confidence(confidence, lengths)
        correct = check_outcomes(correct, lengths, name="correct")
        if correct.ndim != 3 or correct.shape != confidence.shape:
            raise ValueError(
                f"correct must be boolean per-query outcomes of the shape of confidence "
                f"{confidence.shape}, got shape {correct.shape}"
            )
        frames = _check_frames(frames, confidence, lengths)
        if self.threshold is not None and self.coverage is not None:
            raise ValueError("give threshold or coverage, not both: coverage chooses threshold")
        self.lengths_, self.coverage_ = lengths, None
        if self.threshold is not None:
            self.threshold_ = float(self.threshold)
            self.calibration_ = {}
            return self
        evidence = evidence_of(confidence, frames, self.evidence)
        thresholds = self._candidates(evidence)
        met, chunk_length, median = threshold_outcomes(
            evidence, correct, thresholds, lengths, self.target_recall
        )
        sects, mean = 100.0 * met.mean(axis=1), chunk_length.mean(axis=1)
        reached = True
        if self.coverage is None:
            curve = operating_curve(correct, self.target_recall)
            margin = np.minimum(
                margin_above_curve(sects, curve, lengths, median),
                margin_above_curve(sects, curve, lengths, mean),
            )
            # Margins within MARGIN_TOLERANCE of the best are not told apart by a few
            # calibration chunks: take the cheapest of them.
            close = np.flatnonzero(margin >= margin.max() - MARGIN_TOLERANCE)
            best = int(close[np.argmin(mean[close])])
        else:
            # Above: calibrate, fit, its validation wrapper, then the caller.
            best, self.coverage_ = calibrate(self, thresholds, met, chunk_length, "threshold", 3)
            reached = self.coverage_["reached"]
        self.threshold_ = float(thresholds[best])
        self.calibration_ = {
            "thresholds": thresholds,
            "sects": sects,
            "median_length": median,
            "mean_length": mean,
            "reached": reached,
        }
        return self

    @staticmethod
    def _candidates(evidence):
        """0 (always the shortest length), quantiles of the finite evidence, +inf."""
        finite = evidence[np.isfinite(evidence)]
        quantiles = np.quantile(finite, np.linspace(0, 1, N_CANDIDATES)) if finite.size else []
        return np.unique(np.concatenate([[0.0], quantiles, [np.inf]]))

    def predict(self, confidence, *, frames=None):
        """The length each query uses: the shortest whose evidence reaches ``threshold_``.

        Parameters
        ----------
        confidence : array-like of shape (n_chunks, query_size, n_lengths)
            Hypothesis strength of each query's match at each length, as in :meth:`fit`.
        frames : array-like of int, same shape, or None
            As in :meth:`fit`.

        Returns
        -------
        lengths : ndarray of int64, shape (n_chunks, query_size)
            Each one of ``lengths``.
        """
        columns = self._predict_columns(confidence, frames)
        return self.lengths_[columns]

    def _predict_columns(self, confidence, frames):
        check_is_fitted(self)
        confidence = _check_confidence(confidence, self.lengths_)
        frames = _check_frames(frames, confidence, self.lengths_)
        evidence = evidence_of(confidence, frames, self.evidence)
        running_max = np.maximum.accumulate(evidence, axis=-1)
        return _columns(running_max, np.array([self.threshold_]))[0]

    def score(self, confidence, correct, *, frames=None):
        """Score the per-query lengths: the percentage of chunks meeting the target (Sects %).

        Parameters
        ----------
        confidence : array-like of shape (n_chunks, query_size, n_lengths)
            Hypothesis strength of each query's match at each length, as in :meth:`fit`.
        correct : array-like of bool, same shape
            Whether each of these matches is correct, as in :meth:`fit`.
        frames : array-like of int, same shape, or None
            As in :meth:`fit`.

        Returns
        -------
        score : float
            Between 0 and 100.
        """
        columns = self._predict_columns(confidence, frames)
        correct = check_outcomes(correct, self.lengths_, name="correct")
        if correct.shape[:2] != columns.shape:
            raise ValueError(
                f"correct must have the shape of confidence, got {correct.shape[:2]} chunks x "
                f"queries against {columns.shape}"
            )
        return sects_percent(correct, columns, self.target_recall)

    def _save_state(self, storage):
        """The fitted state, for :func:`save_length_rule`."""
        return {
            "threshold_": self.threshold_,
            "lengths_": self.lengths_,
            "calibration_": self.calibration_,
            "coverage_": self.coverage_,
        }

    def _load_state(self, state, storage):
        """Restore what :meth:`_save_state` exported: a threshold that is a number >= 0
        (``threshold`` if given), on the grid of ``lengths``; saves made before ``coverage_``
        have none."""
        lengths = check_saved_grid(state["lengths_"], self.lengths)
        threshold, calibration = state["threshold_"], state["calibration_"]
        coverage = state.get("coverage_")
        # NaN fails the comparison: it would mean the shortest length offline and the
        # longest online.
        if isinstance(threshold, bool) or not isinstance(threshold, Real) or not threshold >= 0:
            raise ValueError(
                f"threshold_={threshold!r} must be a number >= 0 (inf: always the longest length)"
            )
        if self.threshold is not None and threshold != self.threshold:
            raise ValueError(f"threshold_={threshold!r} differs from threshold={self.threshold!r}")
        for name, value, kinds in (
            ("calibration_", calibration, dict),
            ("coverage_", coverage, (dict, type(None))),
        ):
            if not isinstance(value, kinds):
                raise ValueError(f"{name} must be a dict, got {type(value).__name__}")
        self.threshold_, self.lengths_, self.calibration_ = float(threshold), lengths, calibration
        self.coverage_ = coverage

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags = copy.deepcopy(tags.input_tags)
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.target_tags.required = True
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = False
        return tags
