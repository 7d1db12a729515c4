"""The online localizer: each new query frame matched now, by a trailing sequence inside the
window of its position prior, with a fixed, modulated or query-adaptive length."""

import math
import numbers
from collections import OrderedDict

import numpy as np
from sklearn.utils.validation import check_is_fitted
from tqdm.auto import tqdm

from .._compat import StrOptions, validate_parameter_constraints
from .._constraints import (
    LENGTHS,
    NON_NEGATIVE_INT,
    POSITIVE_INT,
    POSITIVE_REAL,
    HasAttributes,
)
from .._validation import check_finite, check_lengths, check_numeric_array
from ..engine._contrast import check_enhance, enhance_rows
from ..engine._grid import DEFAULT_LENGTHS, grid_columns
from ..engine._index import INDEXES, ExactIndex, FaissIndex, check_index_params, import_faiss
from ..engine._matching import best_and_strength
from ..engine._sequences import SequencePlan, stacked_scores
from ..engine._similarity import (
    METRICS,
    ReferenceRows,
    degenerate_rows,
    prepare_pair,
    read_rows,
    warn_degenerate,
)
from ..engine._speed_range import SpeedRangePlan, check_speed_setting, speed_range_scores
from ..model._adaptive import QueryAdaptiveLength, evidence_of
from ..model._window_predictor import window_predictor
from ._results import LocalizationResult, OnlineMatch
from ._tracker import Tracker

__all__ = ["OnlineLocalizer"]

# Query rows read (and checked) at a time by ``localize``; also the windows whose lengths a
# modulator predicts in one call.
_QUERY_BLOCK = 1024
_PREDICT_BLOCK = 256
# Distinct windows whose predicted length ``step`` remembers (least recently used first out).
_LENGTH_CACHE = 4096


class OnlineLocalizer:
    """Causal sequence matching for a robot: localize each new query frame as it arrives.

    Each call to :meth:`step` takes the newest query descriptor and the window ``(start,
    stop)`` of reference frames that the position prior allows, and matches the *trailing*
    sequence of the last ``L`` query frames (this one and the ``L - 1`` before it) against
    every candidate of the window: candidate ``j`` scores the mean frame similarity
    ``S[t - k, j - floor(ref_scale * v * k + 0.5)]`` over ``k = 0 .. L - 1`` at the best of
    the ``velocities`` ``v`` (``S[t - k, j - k]`` with the defaults), dropping the terms
    outside either traverse, and the best candidate wins (ties to the smallest index).
    Sequences may reach outside the window; only the candidates are restricted to it. This
    is exactly the rule of :func:`sequence_sweep` with ``alignment="trailing"``: fed frame by
    frame with the windows of a sweep's chunks, the localizer makes the sweep's decisions.

    The length comes from one of:

    - ``length``: a fixed length;
    - ``selector``, a fitted :class:`SeqLengthModulator` or :class:`FixedSeqLength` (or
      any fitted estimator whose ``predict`` maps a list of reference windows to grid
      lengths): the length predicted from the window's reference frames, remembered per
      distinct window;
    - ``selector``, a fitted :class:`QueryAdaptiveLength`: the shortest grid length whose
      evidence (the confidence, or the confidence times the length, as its ``evidence``
      says) reaches ``threshold_``, else the longest.

    Each step computes the similarities of the new frame to the references its sequences
    will need while the window follows the route, once, and keeps them, with the last query
    frames, in a ring buffer of ``L_max`` frames: later steps read the terms of their
    sequences from it, and only compute the ones an earlier window did not cover. A step
    costs ``O(m n_features + L m)`` for a window of ``m`` frames (``O(L m n_features)`` at
    worst, when the window jumps); the history holds ``O(L_max n_features + L_max m)``
    numbers.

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
        confidence (SeqSLAM's uniqueness; ``QueryAdaptiveLength`` uses it). Any exclusion of
        at least a window's width leaves no rival (``+inf``), and costs no more.
    velocities : sequence of float, optional
        Relative speeds of the reference traverse to search, as in :func:`sequence_sweep`
        (None: ``(1.0,)``, unless ``speed_range`` is given).
    ref_scale : float, default=1.0
        Reference frames per query frame: the slope of the sequences, as a sweep's chunks'.
    enhance : int, optional
        The radius of the local contrast enhancement, as in :func:`sequence_sweep`.
    speed_range : (float, float), optional
        ``(lo, hi)`` instead of ``velocities``: at length ``L`` every velocity ``e / (L -
        1)`` with ``e`` an integer in ``[lo (L - 1), hi (L - 1)]``, as in
        :func:`sequence_sweep`.
    prior : {"track", "global"}, optional
        The localizer's own prior, for a robot without GPS: :meth:`step` and
        :meth:`localize` then take no window. ``"global"`` searches every reference frame;
        ``"track"`` searches globally until its matches agree on a track, then the
        ``track_window`` frames centered where the track predicts the robot is, and searches
        globally again when its matches leave the track (the rule:
        :ref:`def-tracking-prior`). A robot switched on mid-route finds itself.
        None (the default): every step is given its window.
    track_window : int, default=75
        The frames of a tracked window, from 1 to the reference's length (with
        ``prior="track"``; unused otherwise).
    candidates : int, optional
        ``K``: in windows wider than ``K`` frames (a global step), score only the frames
        that the ``K`` best single-frame matches (inside the window) of the sequence's
        frames vote for, each shifted back by its offset, as ``sequence_sweep(...,
        candidates=K)`` does (:ref:`def-candidate-vote`); the rivals of the confidence are
        the scored candidates. The index is kept between steps, and each frame's matches
        are found once per window. Does not combine with ``enhance``.
    index : {"exact", "faiss"}, default="exact"
        How the matches are found, as in :func:`sequence_sweep`.
    index_params : dict, optional
        The faiss index's parameters, as in :func:`sequence_sweep`.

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
    The frame similarities, their enhancement, the sequence sums (in float64, in the
    sweep's order) and the choice of the best candidate are the engine's, shared with the
    sweep. A matrix product rounds the last bit differently by the shape of the call, so a
    similarity may differ from the sweep's by an ulp of float32, and a decision changes only
    where two candidates' scores are within that. Identical reference frames computed in
    one product score identically, so their exact ties go to the smallest index.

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

    Without a window: the localizer's own track, switched on 50 frames into the route.

    >>> queries = reference[50:170] + rng.normal(scale=0.2, size=(120, 16))
    >>> tracking = OnlineLocalizer(reference, length=5, prior="track", track_window=41)
    >>> found = tracking.localize(queries)
    >>> int(found.reference[-1]), int(np.argmax(found.tracked)), bool(found.tracked[-1])
    (169, 10, True)
    """

    # Checked once, in __init__ (the settings are read-only); step, the hot path, checks only
    # its frame and window.
    _parameter_constraints = {
        "reference": ["array-like"],
        "length": [POSITIVE_INT, None],
        "selector": [
            HasAttributes(
                "a fitted SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength", ["predict"]
            ),
            None,
        ],
        "lengths": LENGTHS,
        "metric": [StrOptions(set(METRICS))],
        "exclusion": [NON_NEGATIVE_INT],
        "velocities": ["array-like", POSITIVE_REAL, None],
        "speed_range": ["array-like", None],
        "ref_scale": [POSITIVE_REAL],
        "enhance": [POSITIVE_INT, None],
        "prior": [StrOptions({"track", "global"}), None],
        "track_window": [POSITIVE_INT],
        "candidates": [POSITIVE_INT, None],
        "index": [StrOptions(set(INDEXES))],
        "index_params": [dict, None],
    }
    _localize_constraints = {
        "queries": ["array-like"],
        # None with a prior: the localizer places its own windows.
        "windows": ["array-like", None],
        "reset": ["boolean"],
        "progress": ["boolean", None],
    }

    def __init__(
        self,
        reference,
        *,
        length=None,
        selector=None,
        lengths=DEFAULT_LENGTHS,
        metric="cosine",
        exclusion=2,
        velocities=None,
        ref_scale=1.0,
        enhance=None,
        speed_range=None,
        prior=None,
        track_window=75,
        candidates=None,
        index="exact",
        index_params=None,
    ):
        validate_parameter_constraints(
            self._parameter_constraints,
            {
                "reference": reference,
                "length": length,
                "selector": selector,
                "lengths": lengths,
                "metric": metric,
                "exclusion": exclusion,
                "velocities": velocities,
                "speed_range": speed_range,
                "ref_scale": ref_scale,
                "enhance": enhance,
                "prior": prior,
                "track_window": track_window,
                "candidates": candidates,
                "index": index,
                "index_params": index_params,
            },
            caller_name=type(self).__name__,
        )
        reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
        if reference.shape[0] == 0 or reference.shape[1] == 0:
            raise ValueError(
                f"reference must hold at least one frame and one feature, got shape "
                f"{reference.shape}"
            )
        lengths = check_lengths(lengths)
        if (length is None) == (selector is None):
            raise ValueError(
                "give exactly one of length= (a fixed sequence length) and selector= (a fitted "
                "SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength)"
            )
        self._reference, self._metric, self._lengths = reference, metric, lengths
        self._exclusion = int(exclusion)
        self._velocities, self._speed_range = check_speed_setting(velocities, speed_range)
        if speed_range is not None and candidates is not None:
            raise ValueError(
                "speed_range does not combine with candidates: give velocities for a "
                "candidate search"
            )
        self._ref_scale = float(ref_scale)
        self._enhance = check_enhance(enhance, len(reference))
        # Only a tracked window has to fit: without the track, the setting is unused.
        if prior == "track" and track_window > len(reference):
            raise ValueError(
                f"track_window={track_window} is longer than the reference ({len(reference)} "
                "frames): give at most the reference's length"
            )
        self._prior, self._track_window = prior, int(track_window)
        # A track moves at half the slowest to twice the fastest slope searched: a robot
        # outside that is not matched by the sequences anyway.
        speeds = self._velocities if speed_range is None else np.asarray(speed_range)
        slopes = self._ref_scale * speeds
        self._tracker = (
            None
            if prior is None
            else Tracker(
                len(reference),
                prior,
                self._track_window,
                float(slopes.min()) / 2,
                2 * float(slopes.max()),
            )
        )
        self._candidates = None if candidates is None else int(candidates)
        self._index_name, self._index_params = index, check_index_params(index, index_params)
        if self._candidates is None and (index != "exact" or index_params is not None):
            raise ValueError(
                "index and index_params choose how a candidate search finds its matches; "
                "pass candidates=K with them"
            )
        if self._candidates is not None and self._enhance is not None:
            raise ValueError(
                "candidates does not combine with enhance: the contrast of a frame similarity "
                "needs its 2 R + 1 neighbours, which a candidate search never computes"
            )
        if self._candidates is not None and index == "faiss":
            import_faiss()
        self._index = None  # built at the first global step, kept between steps and resets
        self._selector = selector
        if length is not None:
            self._length = int(length)
            self._mode = "fixed"
            # Terms are added in the order a sweep over the grid adds them.
            plan_lengths = [*lengths[lengths < self._length].tolist(), self._length]
        else:
            self._length = None
            self._mode = self._check_selector(selector, lengths)
            plan_lengths = lengths.tolist()
        if speed_range is not None:
            self._plan = SpeedRangePlan.build(
                plan_lengths, "trailing", speed_range, self._ref_scale
            )
            self._velocities = self._plan.all_velocities
        self._check_reach(plan_lengths[-1], "length" if length is not None else "lengths")
        self._max_length = int(plan_lengths[-1])
        if speed_range is None:
            self._plan = SequencePlan.build(
                plan_lengths, "trailing", self._velocities, self._ref_scale
            )
            # Each term of the plan, in summation order: the age of its query frame (0: the
            # newest) and the step from a candidate to its reference frame, per slope.
            terms = list(self._plan.terms())
            self._term_age = np.array([-offset for _, offset, _ in terms], dtype=np.int64)
            self._term_steps = np.stack([steps for _, _, steps in terms])
        else:
            # Per age of a query frame: the smallest and largest step of its terms over every
            # trajectory that reaches it.
            ages = np.arange(self._max_length)
            low = np.full(self._max_length, np.iinfo(np.int64).max)
            high = np.full(self._max_length, np.iinfo(np.int64).min)
            for length, steps in zip(self._plan.lengths, self._plan.steps):
                age = np.arange(int(length))[::-1]  # offsets -(L-1) .. 0
                np.minimum.at(low, age, steps.min(axis=0))
                np.maximum.at(high, age, steps.max(axis=0))
            self._term_age = ages
            self._term_steps = np.c_[low, high]
        # The references a frame's terms reach while the window follows the route (ref_scale
        # reference frames per query frame), relative to the window it arrived with: computed
        # when it arrives, they spare later extensions.
        drift = np.round(self._ref_scale * self._term_age)[:, None] + self._term_steps
        self._reach = (int(min(0, drift.min())), int(max(0, drift.max())))
        self._window_lengths_cache = OrderedDict()
        self._predict_window = window_predictor(selector) if self._mode == "window" else None
        self._steps_of_size = {}
        self._warned = set()  # the traverses a degenerate frame was named for
        self._references = ReferenceRows(
            reference, metric, lambda frame: self._warn_degenerate("reference", frame)
        )
        self.reset()

    def _check_reach(self, longest, name):
        """Refuse a sequence longer than the reference can hold: its oldest frame, ``a = L -
        1`` frames back, reaches ``floor(0.5 - s a)`` reference frames behind the candidate at
        the smallest slope ``s``, outside the reference for every candidate once ``a > (n -
        0.5) / s``. Older frames add nothing, and the history (sized by ``L``) would grow
        without bound."""
        slope = self._ref_scale * float(self._velocities.min())
        limit = math.floor((len(self._reference) - 0.5) / slope) + 1
        if longest > limit:
            raise ValueError(
                f"{name} asks for sequences of up to {longest} frames, longer than the {limit} a "
                f"reference of {len(self._reference)} frames can hold at a slope of {slope:g} "
                "reference frames per query frame (ref_scale x the slowest velocity): its older "
                "frames would match no reference frame"
            )

    # Settings are read-only: the history is sized by them.
    reference = property(lambda self: self._reference, doc="The reference descriptors.")
    length = property(lambda self: self._length, doc="The fixed length, or None.")
    selector = property(lambda self: self._selector, doc="The fitted selector, or None.")
    lengths = property(lambda self: self._lengths, doc="The length grid (int64 array).")
    metric = property(lambda self: self._metric, doc="The frame similarity.")
    exclusion = property(lambda self: self._exclusion, doc="The confidence's exclusion.")
    velocities = property(lambda self: self._velocities, doc="The velocities searched.")
    ref_scale = property(lambda self: self._ref_scale, doc="Reference frames per query frame.")
    enhance = property(lambda self: self._enhance, doc="The contrast radius, or None.")
    speed_range = property(lambda self: self._speed_range, doc="Speed range ``(lo, hi)``, or None.")
    n_seen = property(lambda self: self._seen, doc="Query frames seen since the last reset.")
    prior = property(lambda self: self._prior, doc="The localizer's own prior, or None.")
    track_window = property(lambda self: self._track_window, doc="Frames of a tracked window.")
    tracking = property(
        lambda self: self._tracker is not None and self._tracker.tracking,
        doc="Whether the next step searches a tracked window (not the whole reference).",
    )
    candidates = property(lambda self: self._candidates, doc="K of candidate steps, or None.")
    index = property(lambda self: self._index_name, doc="The index of candidate steps.")
    index_params = property(lambda self: self._index_params, doc="The faiss parameters.")

    def _check_selector(self, selector, lengths):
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
        size = self._max_length
        # The last query frames as read (float32 rows stay float32, as the sweep reads them).
        self._queries = [None] * size
        # Slot s holds the similarities of its query frame to the references
        # self._start[s] .. self._stop[s] - 1, in self._values[s, :stop - start].
        self._values = np.zeros((size, 0), dtype=np.float32)
        self._start = np.zeros(size, dtype=np.int64)
        self._stop = np.zeros(size, dtype=np.int64)
        self._head, self._seen = -1, 0
        if self._tracker is not None:
            self._tracker.reset()
        # Slot s's top-K matches, and the window they were found in.
        self._matches = [None] * size
        self._matched_in = [None] * size
        return self

    def __repr__(self):
        if self._mode == "fixed":
            how = f"length={self._length}"
        else:
            how = f"selector={type(self._selector).__name__}"
        extra = ""
        if self._speed_range is not None:
            extra += f", speed_range={self._speed_range}"
        elif not np.array_equal(self._velocities, [1.0]):
            extra += f", velocities={self._velocities.tolist()}"
        if self._ref_scale != 1:
            extra += f", ref_scale={self._ref_scale:g}"
        if self._enhance is not None:
            extra += f", enhance={self._enhance}"
        if self._prior is not None:
            extra += f", prior={self._prior!r}"
            if self._prior == "track":
                extra += f", track_window={self._track_window}"
        if self._candidates is not None:
            extra += f", candidates={self._candidates}, index={self._index_name!r}"
        return (
            f"OnlineLocalizer(n_reference={len(self._reference)}, {how}, "
            f"metric={self._metric!r}, exclusion={self._exclusion}{extra})"
        )

    # -- public steps -------------------------------------------------------------------------

    def step(self, descriptor, window=None):
        """Localize the newest query frame.

        Parameters
        ----------
        descriptor : array-like of shape (n_features,)
            The descriptor of the newest query frame.
        window : pair of int, optional
            ``(start, stop)``: the candidates are the reference frames ``start .. stop - 1``
            (half-open, inside the reference traverse, not empty). Required without a
            ``prior``; refused with one, which makes its own.

        Returns
        -------
        match : OnlineMatch
            The matched reference frame, the length used, its confidence and score, and
            whether its window was a tracked one.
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
        self._check_prior_window(window, "window")
        if self._tracker is not None:
            match, tracked = self._prior_step(row)
            return OnlineMatch(*match, tracked=tracked)
        start, stop = self._check_window(window)
        length = self._window_length(start, stop) if self._mode == "window" else None
        return OnlineMatch(*self._step(row, start, stop, length))

    def _prior_step(self, row):
        """A step with the localizer's own prior: the match, and whether it was tracked.

        While the track searches the whole reference, a selector's length gives way to the
        grid's longest: the selector was calibrated inside windows, and a search of the whole
        route needs the strongest evidence to find the track."""
        start, stop, tracked = self._tracker.window()
        searching = self._prior == "track" and not tracked
        if self._mode == "window":
            length = int(self._lengths[-1]) if searching else self._window_length(start, stop)
        else:
            length = None
        match = self._step(row, start, stop, length, longest=searching)
        self._tracker.update(match[0])
        return match, tracked

    def _check_prior_window(self, window, name):
        if self._prior is not None and window is not None:
            raise ValueError(
                f"{name} must be None with prior={self._prior!r}: the localizer makes its own "
                f"windows; give {name} only to a localizer without a prior"
            )
        if self._prior is None and window is None:
            raise ValueError(
                f"{name} is required without a prior: give the reference frames the position "
                f"prior allows, or make the localizer with prior='track' or 'global'"
            )

    def localize(self, queries, windows=None, *, reset=True, progress=None):
        """Localize a whole query traverse, frame by frame, as :meth:`step` would.

        Parameters
        ----------
        queries : array-like of shape (n_queries, n_features)
            Query descriptors in traverse order; a memory map is read a block at a time.
        windows : array-like of int, shape (n_queries, 2) or (2,), optional
            The window ``(start, stop)`` of each query (or one window for all of them).
            Required without a ``prior``; refused with one.
        reset : bool, default=True
            Start a new traverse (forget the history first); False continues the history
            of earlier calls, so that a long traverse can be localized block by block.
        progress : bool, optional
            Show a progress bar. By default, only when the output is a terminal.

        Returns
        -------
        result : LocalizationResult
            ``reference``, ``length``, ``confidence``, ``score`` and ``tracked``, one per
            query.
        """
        validate_parameter_constraints(
            self._localize_constraints,
            {"queries": queries, "windows": windows, "reset": reset, "progress": progress},
            caller_name=f"{type(self).__name__}.localize",
        )
        self._check_prior_window(windows, "windows")
        queries = check_numeric_array(queries, "queries", ndim=2, finite=False)
        n_queries, n_features = queries.shape
        if n_features != self._reference.shape[1]:
            raise ValueError(
                f"queries have {n_features} features but the reference has "
                f"{self._reference.shape[1]}"
            )
        if self._tracker is None:
            windows = self._check_windows(windows, n_queries)
        if reset:
            self.reset()
        reference = np.empty(n_queries, dtype=np.int64)
        used = np.empty(n_queries, dtype=np.int64)
        confidence = np.empty(n_queries, dtype=np.float32)
        score = np.empty(n_queries, dtype=np.float32)
        tracked = np.zeros(n_queries, dtype=bool)
        disable = None if progress is None else not progress
        with tqdm(total=n_queries, desc="localize", unit="frame", disable=disable) as bar:
            for first in range(0, n_queries, _QUERY_BLOCK):
                block = read_rows(queries, first, first + _QUERY_BLOCK)
                check_finite(block, "queries", row_offset=first)
                if self._tracker is not None:
                    self._localize_tracked(
                        block, first, reference, used, confidence, score, tracked
                    )
                    bar.update(len(block))
                    continue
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
        return LocalizationResult(reference, used, confidence, score, tracked)

    def _localize_tracked(self, block, first, reference, used, confidence, score, tracked):
        """The frames of ``block`` with the localizer's own prior, into the result's arrays."""
        for offset in range(len(block)):
            i = first + offset
            match, tracked[i] = self._prior_step(block[offset : offset + 1])
            reference[i], used[i], confidence[i], score[i] = match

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
        if self._predict_window is not None:
            # The paper's model, one window at a time without the framework around predict,
            # its sums moved along the reference from the window before.
            slide = self._predict_window.slide
            return [slide(self._reference_rows, lo, hi) for lo, hi in windows]
        views = [self._reference[start:stop] for start, stop in windows]
        predicted = np.asarray(self._selector.predict(views))
        if predicted.shape != (len(views),):
            raise ValueError(
                f"the selector's predict must return one length per window, got shape "
                f"{predicted.shape} for {len(views)} windows"
            )
        columns = grid_columns(predicted, self._lengths, name="the selector's predicted lengths")
        return self._lengths[columns].tolist()

    def _reference_rows(self, lo, hi):
        """The reference rows ``lo .. hi - 1``, NaN and inf refused."""
        rows = np.asarray(self._reference[lo:hi])
        check_finite(rows, "reference", row_offset=lo)
        return rows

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
        self._queries[self._head] = row
        self._start[self._head] = self._stop[self._head] = 0
        self._matched_in[self._head] = None
        self._seen += 1
        if degenerate_rows(row)[0]:
            self._warn_degenerate("query", self._seen - 1)

    def _warn_degenerate(self, name, frame):
        # Once per traverse and localizer: a robot's stream would repeat it at every frame.
        if name not in self._warned:
            self._warned.add(name)
            warn_degenerate({name: [frame]}, self._metric, streaming=True)

    def _compute(self, slot, lo, hi):
        """Similarities (enhanced, with ``enhance``) of the query frame in ``slot`` to the
        references ``lo .. hi - 1``, by the sweep's arithmetic."""
        radius = self._enhance or 0
        first, last = max(0, lo - radius), min(len(self._reference), hi + radius)
        values = self._references.similarity(self._queries[slot], first, last)
        if not radius:
            return values
        padded = np.zeros(hi - lo + 2 * radius, dtype=np.float32)
        padded[first - (lo - radius) : last - (lo - radius)] = values
        return enhance_rows(padded[None], lo - radius, len(self._reference), radius)[0]

    def _cover(self, slot, lo, hi):
        """Make the slot's similarities cover the references ``lo .. hi - 1``: what an earlier
        window covered is kept, the rest is computed (extending the slot's range when the two
        overlap, replacing it when they do not)."""
        start, stop = int(self._start[slot]), int(self._stop[slot])
        if start <= lo and hi <= stop and start < stop:
            return
        if start < stop and lo <= stop and start <= hi:
            new_start, new_stop = min(start, lo), max(stop, hi)
        else:
            new_start, new_stop, start, stop = lo, hi, lo, lo  # nothing kept
        capacity = self._values.shape[1]
        if new_stop - new_start > capacity:
            # Room for twice the widest range so far: drifting windows extend, not replace.
            grown = np.zeros((self._max_length, 2 * (new_stop - new_start)), dtype=np.float32)
            grown[:, :capacity] = self._values
            self._values = grown
        values = np.empty(new_stop - new_start, dtype=np.float32)
        values[start - new_start : stop - new_start] = self._values[slot, : stop - start]
        if new_start < start:
            values[: start - new_start] = self._compute(slot, new_start, start)
        if stop < new_stop:
            values[stop - new_start :] = self._compute(slot, stop, new_stop)
        self._values[slot, : new_stop - new_start] = values
        self._start[slot], self._stop[slot] = new_start, new_stop

    def _candidate_steps(self, size):
        """``steps[term, slope, u]``: the offset from a window's start to the reference frame
        each term of candidate ``u`` reads (cached per window size)."""
        steps = self._steps_of_size.get(size)
        if steps is None:
            steps = self._term_steps[:, :, None] + np.arange(size)
            self._steps_of_size[size] = steps
            if len(self._steps_of_size) > 64:
                self._steps_of_size.pop(next(iter(self._steps_of_size)))
        return steps

    def _speed_range_scores(self, start, stop):
        """:meth:`_scores` over a speed range: the history as a band of reference frames (its
        rows the frames seen, oldest first), scored by the sweep's kernel."""
        n_reference = len(self._reference)
        n_rows = min(self._seen, self._max_length)
        low, high = self._term_steps[:n_rows, 0], self._term_steps[:n_rows, 1]
        left, right = self._plan.reach(0)
        first = start - left
        band = np.zeros((n_rows, left + stop - start + right), dtype=np.float32)
        for age in range(n_rows):
            slot = (self._head - age) % self._max_length
            lo, hi = max(0, start + int(low[age])), min(n_reference, stop + int(high[age]))
            if lo >= hi:
                continue
            if not (self._start[slot] <= lo and hi <= self._stop[slot]):
                cover_lo, cover_hi = lo, hi
                if age == 0:
                    # A new frame: the references its terms will need while the window
                    # follows the route, in one product.
                    cover_lo = max(0, lo + self._reach[0])
                    cover_hi = min(n_reference, hi + self._reach[1])
                self._cover(slot, cover_lo, cover_hi)
            offset = int(self._start[slot])
            band[n_rows - 1 - age, lo - first : hi - first] = self._values[
                slot, lo - offset : hi - offset
            ]
        frames = (self._seen - 1, start, self._seen, n_reference)
        scores = speed_range_scores(band, n_rows - 1, 1, self._plan, (left, right), 0, frames)
        return scores[:, 0]

    def _scores(self, start, stop):
        """Sequence scores of the candidates ``start .. stop - 1`` at every length of the plan,
        from the history (shape ``(n_lengths, stop - start)``)."""
        n_reference = len(self._reference)
        available = self._term_age < self._seen
        slots = (self._head - self._term_age) % self._max_length
        # The references each term reads, for every candidate; the terms outside the
        # reference traverse, or before the traverse's first frame, are not valid.
        lo = np.maximum(0, start + self._term_steps.min(axis=1))
        hi = np.minimum(n_reference, stop + self._term_steps.max(axis=1))
        covered = (self._start[slots] <= lo) & (hi <= self._stop[slots])
        for term in np.flatnonzero(available & (lo < hi) & ~covered):
            low, high = int(lo[term]), int(hi[term])
            if self._term_age[term] == 0:
                # A new frame: the references its terms will need while the window follows
                # the route, in one product.
                low = max(0, low + self._reach[0])
                high = min(n_reference, high + self._reach[1])
            self._cover(slots[term], low, high)
        steps = self._candidate_steps(stop - start)
        capacity = self._values.shape[1]
        base = slots * capacity - self._start[slots]
        inside = (
            start + self._term_steps.min() >= 0 and stop + self._term_steps.max() <= n_reference
        )
        if inside and available.all():
            # Every term of every candidate inside both traverses: nothing to mask.
            valid = None
            values = self._values.reshape(-1)[(base + start)[:, None, None] + steps]
        else:
            references = start + steps
            valid = available[:, None, None] & (references >= 0) & (references < n_reference)
            cells = base[:, None, None] + references
            values = self._values.reshape(-1)[np.where(valid, cells, 0)]
            values[~valid] = 0
        return stacked_scores(values, valid, self._plan)

    def _step(self, row, start, stop, length, longest=False):
        """Push ``row`` and match it in ``start .. stop - 1``: (reference, length, confidence,
        score). ``length`` is the modulator's length, or None; ``longest`` makes a
        query-adaptive selector take the grid's longest length."""
        self._push(row)
        if self._candidates is not None and stop - start > self._candidates:
            return self._candidate_step(start, stop, length, longest)
        if self._speed_range is None:
            scores = self._scores(start, stop)
        else:
            scores = self._speed_range_scores(start, stop)
        lengths = self._plan.lengths
        if self._mode == "adaptive":
            rows = np.arange(len(lengths))
        elif self._mode == "fixed":
            rows = np.array([len(lengths) - 1])
        else:
            rows = np.flatnonzero(lengths == length)
        best, score, confidence = best_and_strength(scores[rows], self._exclusion)
        return self._choose(start + best, score, confidence, rows, longest)

    def _choose(self, references, score, confidence, rows, longest=False):
        """``(reference, length, confidence, score)`` of the match at the length the mode
        picks among the plan's ``rows`` (the longest, with ``longest``, for a query-adaptive
        selector)."""
        lengths = self._plan.lengths
        choice = 0
        if self._mode == "adaptive" and longest:
            choice = len(lengths) - 1
        elif self._mode == "adaptive":
            # The shortest length whose evidence reaches the threshold, else the longest;
            # near the start (or after a reset) a sequence holds only the frames seen.
            frames = np.minimum(lengths, self._seen)
            evidence = evidence_of(confidence, frames, self._selector.evidence)
            reaching = np.flatnonzero(evidence >= self._selector.threshold_)
            choice = int(reaching[0]) if reaching.size else len(lengths) - 1
        return (
            int(references[choice]),
            int(lengths[rows[choice]]),
            float(confidence[choice]),
            float(score[choice]),
        )

    # -- candidate steps -----------------------------------------------------------------------

    def _slot_matches(self, slot, start, stop):
        """The top-K matches of the slot's query frame inside ``start .. stop - 1``, found once
        per window."""
        if self._matched_in[slot] != (start, stop):
            if self._index is None:
                if self._index_name == "faiss":
                    self._index = FaissIndex(self._reference, self._metric, self._index_params)
                else:
                    # The prepared references are kept: every global step searches them.
                    self._index = ExactIndex(self._reference, self._metric, cache=True)
            k = min(self._candidates, stop - start)
            matches, _ = self._index.search(self._queries[slot], k, start, stop)
            self._matches[slot], self._matched_in[slot] = matches[0], (start, stop)
        return self._matches[slot]

    def _candidate_step(self, start, stop, length, longest=False):
        """A step scoring only the candidates the history's matches vote for."""
        n_reference = len(self._reference)
        lengths = self._plan.lengths
        available = self._term_age < self._seen
        slots = (self._head - self._term_age) % self._max_length
        terms = list(self._plan.terms())
        # The vote: each term's frame's matches, shifted back by the term's steps.
        keys = []
        for term, (index, _, steps) in enumerate(terms):
            if not available[term]:
                continue
            found = self._slot_matches(int(slots[term]), start, stop)
            found = found[found >= 0]
            for step in steps.tolist():
                candidate = found - step
                candidate = candidate[(candidate >= start) & (candidate < stop)]
                keys.append(candidate * len(lengths) + index)
        keys = np.unique(np.concatenate(keys))
        candidates, first = np.unique(keys // len(lengths), return_index=True)
        entry = keys[first] % len(lengths)
        # The terms' similarities, by the sweep's arithmetic, from the query rows kept.
        references = candidates[None, None, :] + self._term_steps[:, :, None]
        valid = available[:, None, None] & (references >= 0) & (references < n_reference)
        frames, position = np.unique(np.where(valid, references, 0), return_inverse=True)
        position = position.reshape(references.shape)
        rows = read_rows(self._reference[frames], 0, len(frames))
        check_finite(rows, "reference")
        values = np.zeros(references.shape, dtype=np.float32)
        for age in np.unique(self._term_age[available]).tolist():
            query = self._queries[(self._head - age) % self._max_length]
            pair = prepare_pair(query, rows, self._metric)
            similarity = pair.similarity()[0]
            of_age = self._term_age == age
            values[of_age] = similarity[position[of_age]]
        values[~valid] = 0
        scores = stacked_scores(values, valid, self._plan)
        scores[entry[None, :] > np.arange(len(lengths))[:, None]] = -np.inf
        if self._mode == "adaptive":
            rows_of = np.arange(len(lengths))
        elif self._mode == "fixed":
            rows_of = np.array([len(lengths) - 1])
        else:
            rows_of = np.flatnonzero(lengths == length)
        chosen_scores = scores[rows_of]
        best = chosen_scores.argmax(axis=1)  # ascending candidates: ties to the smallest
        chosen = candidates[best]
        score = chosen_scores[np.arange(len(rows_of)), best]
        far = np.abs(candidates[None, :] - chosen[:, None]) > self._exclusion
        rival = np.where(far, chosen_scores, -np.inf).max(axis=1)
        with np.errstate(invalid="ignore"):
            confidence = (score - rival).astype(np.float32)
        return self._choose(chosen, score, confidence, rows_of, longest)
