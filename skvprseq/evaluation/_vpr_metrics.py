"""The metrics VPR benchmarks report (Recall@N, precision-recall, AUC-PR, recall at 100 %
precision), per sequence length, from the per-query outcomes of a sweep.

A query of a route lies in several overlapping chunks, each searching its own reference
window, so "the outcome of a query" needs a rule. ``queries="centered"`` (the default) takes
each query once, from the chunk whose query window is centered nearest on it (ties: the
earlier chunk): every query is searched in a prior window around itself, as a coarse GPS
prior centered on the robot would place it, and each query counts once, as in VPR-Bench.
``queries="window"`` takes every query of every chunk, as the sweep defines the outcomes and
as Recall@1 per chunk (and Sects %) averages them: a frame counts once per chunk holding it.
"""

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from sklearn.exceptions import UndefinedMetricWarning
from sklearn.metrics import auc, precision_recall_curve

from .._compat import StrOptions, validate_params
from .._constraints import LENGTHS
from .._validation import check_lengths, read_only
from ..engine._sweep import SweepResult

QUERY_RULES = ("centered", "window")
DEFAULT_N_VALUES = (1, 5, 10)


def _check_sweep(sweep, chunk_indices):
    """The indices of the chunks to count, from a sweep :func:`vpr_metrics`' constraints
    typed already."""
    if not sweep.per_query:
        raise ValueError("the VPR metrics need the per-query outcomes: sweep with per_query=True")
    n_chunks = len(sweep.recall)
    if chunk_indices is None:
        return np.arange(n_chunks)
    indices = np.asarray(chunk_indices)
    if indices.ndim != 1 or indices.size == 0 or indices.dtype.kind not in "iu":
        raise ValueError("chunk_indices must be a non-empty 1-D array of chunk indices")
    if indices.min() < 0 or indices.max() >= n_chunks or len(np.unique(indices)) != len(indices):
        raise ValueError(f"chunk_indices must be distinct chunk indices in [0, {n_chunks})")
    return indices


def centered_windows(query_start, query_size):
    """For each query frame covered by the windows, the window centered nearest on it.

    Window ``c`` holds the frames ``query_start[c] .. query_start[c] + query_size - 1``, its
    centre half-way. Ties go to the window that starts first.

    Returns
    -------
    window, position : ndarray of int
        For each covered frame, in frame order, the index of its window and its position
        inside that window.
    """
    query_start = np.asarray(query_start, dtype=np.int64)
    half = (query_size - 1) / 2
    order = np.lexsort((np.arange(len(query_start)), query_start))
    centres = query_start[order] + half
    frames = np.arange(query_start.min(), query_start.max() + query_size)
    after = np.searchsorted(centres, frames, side="left")
    before = np.clip(after - 1, 0, len(centres) - 1)
    after = np.clip(after, 0, len(centres) - 1)
    # The centre before wins ties: it starts first.
    take_after = (centres[after] - frames) < (frames - centres[before])
    nearest = np.where(take_after, after, before)
    covered = np.abs(frames - centres[nearest]) <= half
    window = order[nearest[covered]]
    return window, frames[covered] - query_start[window]


def _finite_scores(confidence):
    """Confidence as finite float64 scores of the same order: ``+inf`` (no rival candidate
    farther than the exclusion) becomes the largest float, which sklearn accepts."""
    scores = confidence.astype(np.float64)
    scores[np.isposinf(scores)] = np.finfo(np.float64).max
    return scores


def pr_curve(correct, confidence):
    """sklearn's precision-recall curve, or None where no match is correct (no curve)."""
    if not correct.any():
        return None
    with warnings.catch_warnings():
        # All matches correct: precision is 1 everywhere, which sklearn computes but warns of.
        warnings.simplefilter("ignore", UndefinedMetricWarning)
        return precision_recall_curve(correct, _finite_scores(confidence))


@dataclass(frozen=True, eq=False)
class VPRMetrics:
    """The metrics VPR benchmarks report, at every sequence length of a sweep.

    Made by :func:`vpr_metrics`. Precision and recall are those of
    :func:`sklearn.metrics.precision_recall_curve` with the outcome ``correct`` as the label
    and the hypothesis strength ``confidence`` as the score: the matches accepted at a
    confidence threshold, their precision, and the share of the correct matches they keep.

    Attributes
    ----------
    lengths : ndarray of int, shape (n_lengths,)
    n_values : ndarray of int
        The ``N`` of Recall@N.
    queries : {"centered", "window"}
        Which outcomes count (see :func:`vpr_metrics`).
    recall_at_n : ndarray of float, shape (n_lengths, len(n_values))
        The share of the queries whose best correct candidate ranks ``N`` or better
        (``rank`` of the sweep); a query with no correct candidate in its window is a miss.
    auc_pr : ndarray of float, shape (n_lengths,)
        The area under the precision-recall curve (:func:`sklearn.metrics.auc`, trapezoids),
        NaN at a length where no match is correct.
    recall_at_full_precision : ndarray of float, shape (n_lengths,)
        The largest recall of the curve at precision 1: the share of the correct matches
        accepted above the strongest wrong one (NaN where no match is correct).
    correct : ndarray of bool, shape (n_queries, n_lengths)
        The outcomes that count, one row per query (``queries="centered"``) or per query of
        each chunk (``"window"``).
    confidence : ndarray of float32, shape (n_queries, n_lengths)
        Their hypothesis strengths.
    rank : ndarray of int32, shape (n_queries, n_lengths)
        Their ranks.
    """

    lengths: np.ndarray
    n_values: np.ndarray
    queries: str
    correct: np.ndarray = field(repr=False)
    confidence: np.ndarray = field(repr=False)
    rank: np.ndarray = field(repr=False)
    recall_at_n: np.ndarray = field(init=False)
    auc_pr: np.ndarray = field(init=False)
    recall_at_full_precision: np.ndarray = field(init=False)

    def __post_init__(self):
        for name in ("lengths", "n_values", "correct", "confidence", "rank"):
            object.__setattr__(self, name, read_only(getattr(self, name)))
        ranked = (self.rank[:, :, None] >= 1) & (self.rank[:, :, None] <= self.n_values)
        area, full = [], []
        for column in range(len(self.lengths)):
            curve = self.precision_recall_curve(column)
            if curve is None:
                area.append(math.nan)
                full.append(math.nan)
                continue
            precision, recall, _ = curve
            area.append(auc(recall, precision))
            full.append(recall[precision == 1].max())
        computed = {
            "recall_at_n": ranked.mean(axis=0),
            "auc_pr": np.array(area),
            "recall_at_full_precision": np.array(full),
        }
        for name, values in computed.items():
            object.__setattr__(self, name, read_only(values))

    @property
    def n_queries(self):
        """How many outcomes count at each length."""
        return len(self.correct)

    def precision_recall_curve(self, column):
        """The precision-recall curve of the matches at the length of ``column``.

        Parameters
        ----------
        column : int
            The column of the length (an index into ``lengths``).

        Returns
        -------
        tuple of ndarray, or None
            ``(precision, recall, thresholds)`` of
            :func:`sklearn.metrics.precision_recall_curve`; None where no match is correct.
            Thresholds of ``+inf`` confidence (no rival candidate) show as the largest float.
        """
        return pr_curve(self.correct[:, column], self.confidence[:, column])

    def to_dict(self):
        """The metrics as plain Python types, per length."""

        def plain(values):
            return [None if math.isnan(value) else value for value in values.tolist()]

        return {
            "queries": self.queries,
            "n_queries": self.n_queries,
            "lengths": self.lengths.tolist(),
            "recall_at_n": {
                str(n): plain(self.recall_at_n[:, k]) for k, n in enumerate(self.n_values)
            },
            "auc_pr": plain(self.auc_pr),
            "recall_at_full_precision": plain(self.recall_at_full_precision),
        }

    def table(self, markdown=False):
        """The metrics as table lines, a row per length.

        Parameters
        ----------
        markdown : bool, default=False
            Markdown table lines instead of aligned text.

        Returns
        -------
        list of str
            The header (in Markdown, then its separator) and one line per length.
        """
        headers = [
            "Len",
            *(f"R@{n}" for n in self.n_values),
            "AUC-PR",
            "R@100%P",
        ]
        rows = [
            [
                str(length),
                *(f"{value:.3f}" for value in self.recall_at_n[column]),
                *(
                    "n/a" if math.isnan(value) else f"{value:.3f}"
                    for value in (self.auc_pr[column], self.recall_at_full_precision[column])
                ),
            ]
            for column, length in enumerate(self.lengths)
        ]
        if markdown:
            return [
                "| " + " | ".join(headers) + " |",
                "|" + "---:|" * len(headers),
                *("| " + " | ".join(row) + " |" for row in rows),
            ]
        widths = [max(len(text) for text in column) for column in zip(headers, *rows)]
        return [
            "  ".join(f"{text:>{width}}" for text, width in zip(line, widths))
            for line in (headers, *rows)
        ]

    def describe(self):
        """What the numbers count, in one sentence."""
        which = {
            "centered": "each query once, in the window centered nearest on it",
            "window": "every query of every window",
        }[self.queries]
        return (
            f"VPR metrics over {self.n_queries} queries ({which}); precision-recall by the "
            "match confidence (sklearn.metrics), recall as the share of correct matches kept."
        )


@validate_params(
    {
        "sweep": [SweepResult],
        "n_values": LENGTHS,
        "queries": [StrOptions(set(QUERY_RULES))],
        "chunk_indices": ["array-like", None],
    },
    prefer_skip_nested_validation=True,
)
def vpr_metrics(sweep, *, n_values=DEFAULT_N_VALUES, queries="centered", chunk_indices=None):
    """Recall@N, the precision-recall curve, AUC-PR and recall at 100 % precision of a sweep,
    at every sequence length.

    Built on the sweep's per-query outcomes: ``rank`` gives Recall@N, ``correct`` and
    ``confidence`` the precision-recall curve (:func:`sklearn.metrics.precision_recall_curve`
    and :func:`sklearn.metrics.auc`).

    Parameters
    ----------
    sweep : SweepResult
        A sweep with ``per_query=True``.
    n_values : sequence of int, default=(1, 5, 10)
        The ``N`` of Recall@N, strictly increasing.
    queries : {"centered", "window"}, default="centered"
        Which outcomes count, since a query lies in several overlapping chunks:
        ``"centered"`` each query once, from the chunk whose query window is centered nearest
        on it (ties: the earlier chunk), as VPR-Bench counts queries, each searched in a
        prior window around itself; ``"window"`` every query of every chunk, as the sweep
        and the per-chunk recall count them.
    chunk_indices : array-like of int, optional
        The indices of the chunks to count, rows of the sweep's ``recall`` (e.g. the test
        part of a protocol's split); all by default. Indices, not a :class:`Chunks`: the
        outcomes are the sweep's, chunk by chunk.

    Returns
    -------
    metrics : VPRMetrics

    Notes
    -----
    The hypothesis strength ``confidence`` is ``+inf`` where a window holds no candidate
    farther than the sweep's ``exclusion`` from the match; such matches rank above every
    other. A match whose score ties exactly with a wrong candidate of smaller index is a
    miss in ``correct`` but has rank 1, so Recall@1 can exceed the share of correct matches
    by such ties.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import ground_truth_from_tolerance, make_chunks, sequence_sweep
    >>> from skvprseq.evaluation import vpr_metrics
    >>> rng = np.random.default_rng(0)
    >>> route = rng.random((300, 32)).astype(np.float32)
    >>> query = route + rng.normal(scale=0.4, size=route.shape).astype(np.float32)
    >>> sweep = sequence_sweep(query, route, ground_truth_from_tolerance(300, tolerance=1),
    ...                        make_chunks(300, size=50, step=25), lengths=[1, 5],
    ...                        per_query=True)
    >>> metrics = vpr_metrics(sweep)
    >>> metrics.n_queries, metrics.recall_at_n.shape
    (300, (2, 3))
    >>> bool(metrics.auc_pr[1] > metrics.auc_pr[0])
    True
    """
    chunks = _check_sweep(sweep, chunk_indices)
    n_values = check_lengths(n_values, name="n_values")
    if queries == "centered":
        window, position = centered_windows(
            sweep.chunks.query_start[chunks], sweep.chunks.query_size
        )

        def outcomes(values):
            return values[chunks[window], position]

    else:

        def outcomes(values):
            return values[chunks].reshape(-1, len(sweep.lengths))

    return VPRMetrics(
        lengths=sweep.lengths,
        n_values=n_values,
        queries=queries,
        correct=outcomes(sweep.correct),
        confidence=outcomes(sweep.confidence),
        rank=outcomes(sweep.rank),
    )
