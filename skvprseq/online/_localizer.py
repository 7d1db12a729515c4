"""The online localizer: each new query frame matched now, by a trailing sequence inside the
window of its position prior, with a fixed, modulated or query-adaptive length."""

import numbers
from collections import OrderedDict

import numpy as np
from sklearn.utils.validation import check_is_fitted
from tqdm.auto import tqdm

from .._validation import check_finite, check_int, check_lengths, check_numeric_array
from ..engine._grid import DEFAULT_LENGTHS, grid_columns
from ..engine._matching import (
    METRICS,
    common_scale,
    frame_similarity,
    narrowed,
    prepare_rows,
    read_rows,
    shift_rows,
)
from ..model._adaptive import QueryAdaptiveLength, evidence_of
from ._results import LocalizationResult, OnlineMatch

__all__ = ["OnlineLocalizer"]

# Query rows read (and checked) at a time by ``localize``; also the windows whose lengths a
# modulator predicts in one call.
_QUERY_BLOCK = 1024
_PREDICT_BLOCK = 256
# Distinct windows whose predicted length ``step`` remembers (least recently used first out).
_LENGTH_CACHE = 4096


def _einsum_dot(query, reference):
    # numpy's einsum sums each dot product the same way whatever the number and position of
    # the references, unlike BLAS (a matrix-vector product rounds identical reference rows
    # differently by their position): identical references tie exactly, as offline.
    return np.einsum("ij,kj->ik", query, reference)


class OnlineLocalizer:
    """Causal sequence matching for a robot: localize each new query frame as it arrives.

    Each call to :meth:`step` takes the newest query descriptor and the window ``(start,
    stop)`` of reference frames that the position prior allows, and matches the *trailing*
    sequence of the last ``L`` query frames (this one and the ``L - 1`` before it) against
    every candidate of the window: candidate ``j`` scores the mean frame similarity
    ``S[t - k, j - k]`` over ``k = 0 .. L - 1``, dropping the terms before the start of
    either traverse, and the best candidate wins (ties to the smallest index). Sequences may
    reach outside the window; only the candidates are restricted to it. This is exactly the
    rule of :func:`sequence_sweep` with ``alignment="trailing"``: fed frame by frame with
    the windows of a sweep's chunks, the localizer makes the sweep's decisions.

    The length comes from one of:

    - ``length``: a fixed length;
    - ``selector``, a fitted :class:`SeqLengthModulator` or :class:`FixedSeqLength` (or
      any fitted estimator whose ``predict`` maps a list of reference windows to grid
      lengths): the length predicted from the window's reference frames, remembered per
      distinct window;
    - ``selector``, a fitted :class:`QueryAdaptiveLength`: the shortest grid length whose
      evidence (the confidence, or the confidence times the length, as its ``evidence``
      says) reaches ``threshold_``, growing the sequence one grid length at a time and
      stopping at the longest.

    Each step computes the similarities of the new frame to the window's references once,
    and keeps them, with the last query frames, in a ring buffer of ``L_max`` frames: later
    steps read the terms of their sequences from it, and only compute the ones an earlier
    window did not cover. A step costs ``O(m n_features + L m)`` for a window of ``m``
    frames (``O(L m n_features)`` at worst, when the window jumps); the history holds
    ``O(L_max n_features + L_max m)`` numbers.

    Parameters
    ----------
    reference : array-like of shape (n_reference, n_features)
        Reference descriptors in traverse order; a memory map is read one window at a time.
    length : int, optional
        A fixed sequence length. Give ``length`` or ``selector``, not both.
    selector : estimator, optional
        A fitted :class:`SeqLengthModulator`, :class:`FixedSeqLength` or
        :class:`QueryAdaptiveLength`, whose grid must be ``lengths``.
    lengths : sequence of int, default=(1, 3, ..., 21)
        The length grid of the selector, increasing; its longest length sizes the history.
        With a fixed ``length`` it only sets the order in which the terms of a sequence are
        summed (the sweep's order over this grid, so that sums agree with a sweep's to the
        last bit).
    metric : {"cosine", "euclidean"}, default="cosine"
        Frame similarity: cosine similarity, or negative Euclidean distance.
    exclusion : int, default=2
        Candidates within ``exclusion`` frames of the best one are not its rivals in the
        confidence (SeqSLAM's uniqueness; ``QueryAdaptiveLength`` uses it).

    Attributes
    ----------
    n_seen : int
        Query frames seen since construction or the last :meth:`reset`.

    See Also
    --------
    sequence_sweep : The offline rule, with ``alignment="trailing"``.
    aligned_windows, windows_from_positions : Priors, from frame indices or positions.
    save_localizer, load_localizer : Persistence without pickle.

    Notes
    -----
    The frame similarities are computed by the offline sweep's arithmetic (shared
    normalization and distance formula); the dot products use numpy's ``einsum``, whose
    rounding does not depend on how many references a call holds, so that identical
    references tie exactly. Sums run in float64 in the sweep's order. A BLAS matrix product
    rounds the last bit differently by the shape of the call, offline as online, so scores
    may differ from a sweep's by an ulp of float32; a decision changes only where two
    candidates' scores are within that.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import OnlineLocalizer
    >>> rng = np.random.default_rng(0)
    >>> reference = rng.random((200, 16)).astype(np.float32)
    >>> localizer = OnlineLocalizer(reference, length=5)
    >>> for t in range(120):  # the robot drives along the reference route
    ...     noisy = reference[t] + rng.normal(scale=0.2, size=16)
    ...     match = localizer.step(noisy, window=(max(0, t - 20), t + 20))
    >>> match.reference, match.length
    (119, 5)
    """

    def __init__(
        self,
        reference,
        *,
        length=None,
        selector=None,
        lengths=DEFAULT_LENGTHS,
        metric="cosine",
        exclusion=2,
    ):
        reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
        if reference.shape[0] == 0 or reference.shape[1] == 0:
            raise ValueError(
                f"reference must hold at least one frame and one feature, got shape "
                f"{reference.shape}"
            )
        if metric not in METRICS:
            raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
        lengths = check_lengths(lengths)
        if (length is None) == (selector is None):
            raise ValueError(
                "give exactly one of length= (a fixed sequence length) and selector= (a fitted "
                "SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength)"
            )
        self._reference, self._metric, self._lengths = reference, metric, lengths
        self._exclusion = check_int(exclusion, "exclusion", minimum=0)
        self._selector = selector
        if length is not None:
            self._length = check_int(length, "length", minimum=1)
            self._mode = "fixed"
            self._max_length = self._length
            # Terms are added in the order a sweep over the grid adds them.
            self._increments = [*lengths[lengths < self._length].tolist(), self._length]
        else:
            self._length = None
            self._mode = self._check_selector(selector, lengths)
            self._max_length = int(lengths[-1])
            self._increments = lengths.tolist()
        self._window_lengths_cache = OrderedDict()
        self.reset()

    # Settings are read-only: the history is sized by them.
    reference = property(lambda self: self._reference, doc="The reference descriptors.")
    length = property(lambda self: self._length, doc="The fixed length, or None.")
    selector = property(lambda self: self._selector, doc="The fitted selector, or None.")
    lengths = property(lambda self: self._lengths, doc="The length grid (int64 array).")
    metric = property(lambda self: self._metric, doc="The frame similarity.")
    exclusion = property(lambda self: self._exclusion, doc="The confidence's exclusion.")
    n_seen = property(lambda self: self._seen, doc="Query frames seen since the last reset.")

    def _check_selector(self, selector, lengths):
        if not hasattr(selector, "predict"):
            raise TypeError(
                "selector must be a fitted SeqLengthModulator, FixedSeqLength or "
                f"QueryAdaptiveLength, got {type(selector).__name__}"
            )
        check_is_fitted(selector)
        grid = getattr(selector, "lengths_", None)
        if grid is None:
            grid = getattr(getattr(selector, "best_estimator_", None), "lengths_", None)
        if grid is not None and not np.array_equal(grid, lengths):
            raise ValueError(
                f"lengths must be the grid the selector was fitted on, {np.asarray(grid).tolist()}"
                f", got {lengths.tolist()}: pass lengths=selector.lengths_"
            )
        return "adaptive" if isinstance(selector, QueryAdaptiveLength) else "window"

    def reset(self):
        """Forget the history: the next frame starts a traverse.

        The lengths a modulator predicted for windows are kept: they depend on the
        reference only.

        Returns
        -------
        self : OnlineLocalizer
        """
        size, n_features = self._max_length, self._reference.shape[1]
        # The last query frames: unit rows for the cosine, the descriptors (in float64, so
        # that a shift keeps their precision) for the euclidean.
        dtype = np.float32 if self._metric == "cosine" else np.float64
        self._queries = np.zeros((size, n_features), dtype=dtype)
        # Slot s holds the similarities of its query frame to the references
        # self._row_start[s] .. self._row_stop[s] - 1, in self._rows[s, :stop - start].
        self._rows = np.zeros((size, 0), dtype=np.float32)
        self._row_start = [0] * size
        self._row_stop = [0] * size
        self._head, self._seen = -1, 0
        return self

    def __repr__(self):
        if self._mode == "fixed":
            how = f"length={self._length}"
        else:
            how = f"selector={type(self._selector).__name__}"
        return (
            f"OnlineLocalizer(n_reference={len(self._reference)}, {how}, "
            f"metric={self._metric!r}, exclusion={self._exclusion})"
        )

    # -- public steps -------------------------------------------------------------------------

    def step(self, descriptor, window):
        """Localize the newest query frame.

        Parameters
        ----------
        descriptor : array-like of shape (n_features,)
            The descriptor of the newest query frame.
        window : pair of int
            ``(start, stop)``: the candidates are the reference frames ``start .. stop - 1``
            (half-open, inside the reference traverse, not empty).

        Returns
        -------
        match : OnlineMatch
            The matched reference frame, the length used, its confidence and score.
        """
        n_features = self._reference.shape[1]
        array = np.asarray(descriptor)
        if array.dtype.kind not in "fiu":
            raise TypeError(
                f"descriptor must hold real numbers, got an array of dtype {array.dtype}"
            )
        if array.shape not in ((n_features,), (1, n_features)):
            raise ValueError(
                f"descriptor must be one query frame of {n_features} features, shape "
                f"({n_features},), got shape {array.shape}"
            )
        row = read_rows(array.reshape(1, n_features), 0, 1)
        if not np.isfinite(row).all():
            raise ValueError("descriptor must be finite: it holds NaN or inf")
        start, stop = self._check_window(window)
        length = self._window_length(start, stop) if self._mode == "window" else None
        return OnlineMatch(*self._step(row, start, stop, length))

    def localize(self, queries, windows, *, reset=True, progress=None):
        """Localize a whole query traverse, frame by frame, as :meth:`step` would.

        Parameters
        ----------
        queries : array-like of shape (n_queries, n_features)
            Query descriptors in traverse order; a memory map is read a block at a time.
        windows : array-like of int, shape (n_queries, 2) or (2,)
            The window ``(start, stop)`` of each query (or one window for all of them).
        reset : bool, default=True
            Start a new traverse (forget the history first); False continues the history
            of earlier calls, so that a long traverse can be localized block by block.
        progress : bool, optional
            Show a progress bar. By default, only when the output is a terminal.

        Returns
        -------
        result : LocalizationResult
            ``reference``, ``length``, ``confidence`` and ``score``, one per query.
        """
        queries = check_numeric_array(queries, "queries", ndim=2, finite=False)
        n_queries, n_features = queries.shape
        if n_features != self._reference.shape[1]:
            raise ValueError(
                f"queries have {n_features} features but the reference has "
                f"{self._reference.shape[1]}"
            )
        windows = self._check_windows(windows, n_queries)
        if not isinstance(reset, (bool, np.bool_)):
            raise TypeError(f"reset must be True or False, got {reset!r}")
        if progress is not None and not isinstance(progress, (bool, np.bool_)):
            raise TypeError(f"progress must be True, False or None, got {progress!r}")
        if reset:
            self.reset()
        reference = np.empty(n_queries, dtype=np.int64)
        used = np.empty(n_queries, dtype=np.int64)
        confidence = np.empty(n_queries, dtype=np.float32)
        score = np.empty(n_queries, dtype=np.float32)
        disable = None if progress is None else not progress
        with tqdm(total=n_queries, desc="localize", unit="frame", disable=disable) as bar:
            for first in range(0, n_queries, _QUERY_BLOCK):
                block = read_rows(queries, first, first + _QUERY_BLOCK)
                check_finite(block, "queries", row_offset=first)
                part = windows[first : first + len(block)]
                starts, stops = part[:, 0].tolist(), part[:, 1].tolist()
                if self._mode == "window":
                    lengths = self._window_lengths(part)
                else:
                    lengths = [None] * len(block)
                for offset in range(len(block)):
                    i = first + offset
                    reference[i], used[i], confidence[i], score[i] = self._step(
                        block[offset : offset + 1], starts[offset], stops[offset], lengths[offset]
                    )
                bar.update(len(block))
        return LocalizationResult(reference, used, confidence, score)

    # -- validation -----------------------------------------------------------------------------

    def _check_window(self, window):
        try:
            start, stop = window
        except (TypeError, ValueError):
            raise TypeError(
                f"window must be a pair (start, stop) of reference indices, got {window!r}"
            ) from None
        for value in (start, stop):
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
                raise TypeError(f"window must be a pair (start, stop) of integers, got {window!r}")
        start, stop = int(start), int(stop)
        if not 0 <= start < stop <= len(self._reference):
            raise ValueError(
                f"window must be a non-empty range of reference frames inside the reference "
                f"traverse, 0 <= start < stop <= {len(self._reference)}, got ({start}, {stop})"
            )
        return start, stop

    def _check_windows(self, windows, n_queries):
        array = np.asarray(windows)
        if array.dtype.kind not in "iu":
            raise TypeError(
                f"windows must be an integer array of (start, stop) pairs, got dtype {array.dtype}"
            )
        if array.shape == (2,):
            array = np.broadcast_to(array, (n_queries, 2))
        if array.shape != (n_queries, 2):
            raise ValueError(
                f"windows must have shape (n_queries, 2) = ({n_queries}, 2), one (start, stop) "
                f"per query, got shape {array.shape}"
            )
        array = array.astype(np.int64)
        bad = (
            (array[:, 0] < 0) | (array[:, 0] >= array[:, 1]) | (array[:, 1] > len(self._reference))
        )
        if bad.any():
            index = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"windows[{index}] = {tuple(array[index].tolist())} is not a non-empty range of "
                f"reference frames inside the reference traverse: need 0 <= start < stop <= "
                f"{len(self._reference)}"
            )
        return array

    # -- lengths from a selector ---------------------------------------------------------------

    def _predict_lengths(self, windows):
        """The selector's length for each ``(start, stop)`` window (a list)."""
        views = [self._reference[start:stop] for start, stop in windows]
        predicted = np.asarray(self._selector.predict(views))
        if predicted.shape != (len(views),):
            raise ValueError(
                f"the selector's predict must return one length per window, got shape "
                f"{predicted.shape} for {len(views)} windows"
            )
        columns = grid_columns(predicted, self._lengths, name="the selector's predicted lengths")
        return self._lengths[columns].tolist()

    def _window_length(self, start, stop):
        cache = self._window_lengths_cache
        key = (start, stop)
        if key in cache:
            cache.move_to_end(key)
            return cache[key]
        (length,) = self._predict_lengths([key])
        cache[key] = length
        if len(cache) > _LENGTH_CACHE:
            cache.popitem(last=False)
        return length

    def _window_lengths(self, windows):
        """The length of every query's window, predicting each distinct window once."""
        distinct, inverse = np.unique(windows, axis=0, return_inverse=True)
        keys = [tuple(pair) for pair in distinct.tolist()]
        known = self._window_lengths_cache
        missing = [key for key in keys if key not in known]
        predicted = {}
        for first in range(0, len(missing), _PREDICT_BLOCK):
            part = missing[first : first + _PREDICT_BLOCK]
            predicted.update(zip(part, self._predict_lengths(part)))
        values = np.array([known[key] if key in known else predicted[key] for key in keys])
        return values[inverse.reshape(-1)].tolist()

    # -- the matcher ---------------------------------------------------------------------------

    def _push(self, row):
        """Make the newest query row frame 0 of the history."""
        self._head = (self._head + 1) % self._max_length
        if self._metric == "cosine":
            row, _ = prepare_rows(row, "cosine")
        self._queries[self._head] = row[0]
        self._row_start[self._head] = self._row_stop[self._head] = 0
        self._seen += 1

    def _compute(self, slot, lo, hi):
        """Similarities of the query frame in ``slot`` to the references ``lo .. hi - 1``."""
        raw = read_rows(self._reference, lo, hi)
        check_finite(raw, "reference", row_offset=lo)
        query, query_sq, scale = self._queries[slot : slot + 1], None, None
        if self._metric == "euclidean":
            # Distances do not change under a common shift; the newest query frame, close
            # to the window, keeps |q|^2 + |r|^2 - 2 q.r from cancelling in float32 (the
            # newest frame's own distances come out as |r - q|^2 directly).
            shift = narrowed(self._queries[self._head])
            query, raw = shift_rows(query, shift), shift_rows(raw, shift)
            scale = common_scale(query, raw)
            query, query_sq = prepare_rows(query, "euclidean", scale)
        prepared, squared = prepare_rows(raw, self._metric, scale)
        return frame_similarity(
            query, prepared, self._metric, query_sq, squared, scale=scale, dot=_einsum_dot
        )[0]

    def _similarities(self, k, lo, hi):
        """Similarities of query frame ``t - k`` to the references ``lo .. hi - 1``.

        Read from the history where an earlier window covered them; the rest is computed
        and kept, extending the slot's range when the two overlap.
        """
        slot = (self._head - k) % self._max_length
        start, stop = self._row_start[slot], self._row_stop[slot]
        if start <= lo and hi <= stop and start < stop:
            return self._rows[slot, lo - start : hi - start]
        capacity = self._rows.shape[1]
        if (
            start < stop
            and lo <= stop
            and start <= hi
            and max(stop, hi) - min(start, lo) <= capacity
        ):
            new_start, new_stop = min(start, lo), max(stop, hi)
        else:
            new_start, new_stop, start, stop = lo, hi, lo, lo  # nothing kept
        if new_stop - new_start > capacity:
            # Room for twice the widest range so far: drifting windows extend, not replace.
            grown = np.zeros((self._max_length, 2 * (new_stop - new_start)), dtype=np.float32)
            grown[:, :capacity] = self._rows
            self._rows = grown
        values = np.empty(new_stop - new_start, dtype=np.float32)
        values[start - new_start : stop - new_start] = self._rows[slot, : stop - start]
        if new_start < start:
            values[: start - new_start] = self._compute(slot, new_start, start)
        if stop < new_stop:
            values[stop - new_start :] = self._compute(slot, stop, new_stop)
        self._rows[slot, : new_stop - new_start] = values
        self._row_start[slot], self._row_stop[slot] = new_start, new_stop
        return self._rows[slot, lo - new_start : hi - new_start]

    def _evaluate(self, total, start, stop, length):
        """Best candidate, its confidence and score, at ``length`` from the sums ``total``."""
        available = min(length, self._seen)
        if start + 1 >= available:
            counts = available
        else:
            # Candidate j has only j + 1 terms when the sequence reaches before reference 0.
            counts = np.minimum(available, np.arange(start + 1, stop + 1))
        scores = (total / counts).astype(np.float32)
        best = int(scores.argmax())
        left, right = max(0, best - self._exclusion), best + self._exclusion + 1
        score = scores[best]
        if left > 0 and right < len(scores):
            rival = max(scores[:left].max(), scores[right:].max())
        elif left > 0:
            rival = scores[:left].max()
        elif right < len(scores):
            rival = scores[right:].max()
        else:
            return start + best, float("inf"), float(score)
        # float32 arithmetic, as the sweep's confidence.
        return start + best, float(score - rival), float(score)

    def _step(self, row, start, stop, length):
        """Push ``row`` and match it in ``start .. stop - 1``: (reference, length, confidence,
        score). ``length`` is the modulator's length, or None."""
        self._push(row)
        if self._mode == "fixed":
            length = self._length
        total = np.zeros(stop - start, dtype=np.float64)
        threshold = self._selector.threshold_ if self._mode == "adaptive" else None
        previous = 0
        for current in self._increments:
            # The terms current - 1 .. previous, in the order the sweep adds them.
            for k in range(min(current, self._seen) - 1, previous - 1, -1):
                lo, hi = max(start - k, 0), stop - k
                if lo < hi:
                    total[lo - (start - k) :] += self._similarities(k, lo, hi)
            previous = current
            if threshold is not None:
                match = self._evaluate(total, start, stop, current)
                evidence = evidence_of(match[1], current, self._selector.evidence)
                if evidence >= threshold or current == self._increments[-1]:
                    return match[0], current, match[1], match[2]
            elif current == length:
                match = self._evaluate(total, start, stop, current)
                return match[0], current, match[1], match[2]
        raise AssertionError("unreachable: the length is one of the increments")
