"""Chunks: the overlapping coarse-position-prior windows a traverse pair is cut into, placed by
the frame rates (:func:`make_chunks`), the ground truth or the positions of the two traverses."""

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import as_strided

from .._compat import validate_parameter_constraints, validate_params
from .._constraints import POSITIVE_INT, POSITIVE_REAL
from .._validation import check_numeric_array, read_only
from ._ground_truth import as_ground_truth, check_positions


@dataclass(frozen=True, eq=False)
class Chunks:
    """Query windows and the reference windows their coarse position prior allows.

    Chunk ``c`` holds the queries ``query_start[c] : query_start[c] + query_size``; their
    candidate matches are the references ``reference_start[c] : reference_start[c] +
    reference_size``. Build it with :func:`make_chunks`, :func:`chunks_from_ground_truth` or
    :func:`chunks_from_positions`.

    Attributes
    ----------
    query_start, reference_start : ndarray of int64, shape (n_chunks,)
        First query and first reference frame of each chunk.
    query_size, reference_size : int
        Window lengths, in query and in reference frames.
    n_query, n_reference : int
        Lengths of the traverses the chunks were cut from.
    ref_scale : float
        Reference frames per query frame: the slope of the sequences matched in the windows
        (a sequence pairs query frame ``i + k`` with reference frame ``j + floor(ref_scale *
        v * k + 0.5)`` at velocity ``v``; see :func:`sequence_sweep`).

    Examples
    --------
    >>> from skvprseq import make_chunks
    >>> chunks = make_chunks(100, size=30, step=20)
    >>> len(chunks), chunks.query_start.tolist()
    (4, [0, 20, 40, 60])
    >>> chunks[[1, 3]].reference_start.tolist()
    [20, 60]
    """

    query_start: np.ndarray
    reference_start: np.ndarray
    query_size: int
    reference_size: int
    n_query: int
    n_reference: int
    ref_scale: float = 1.0

    # Checked as an estimator's parameters are (a class attribute, not a field).
    _parameter_constraints = {
        "query_start": ["array-like"],
        "reference_start": ["array-like"],
        "query_size": [POSITIVE_INT],
        "reference_size": [POSITIVE_INT],
        "n_query": [POSITIVE_INT],
        "n_reference": [POSITIVE_INT],
        "ref_scale": [POSITIVE_REAL],
    }

    def __post_init__(self):
        validate_parameter_constraints(
            self._parameter_constraints,
            {name: getattr(self, name) for name in self._parameter_constraints},
            caller_name=type(self).__name__,
        )
        # Python numbers: numpy's would overflow in the products of the windows' ends.
        for name in ("query_size", "reference_size", "n_query", "n_reference"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "ref_scale", float(self.ref_scale))
        for name, size, n_frames in (
            ("query_start", self.query_size, self.n_query),
            ("reference_start", self.reference_size, self.n_reference),
        ):
            starts = np.asarray(getattr(self, name))
            if starts.ndim != 1 or (starts.size and starts.dtype.kind not in "iu"):
                raise TypeError(
                    f"{name} must be a 1-D array of integer frame indices, got dtype "
                    f"{starts.dtype} and shape {starts.shape}"
                )
            if starts.size and (starts.min() < 0 or starts.max() + size > n_frames):
                raise ValueError(
                    f"{name} must place every window inside the traverse: starts from "
                    f"{starts.min()} to {starts.max()} with windows of {size} frames, in "
                    f"{n_frames} frames"
                )
            object.__setattr__(self, name, read_only(starts, np.int64))
        if len(self.query_start) != len(self.reference_start):
            raise ValueError(
                f"query_start and reference_start must have one entry per chunk, got "
                f"{len(self.query_start)} and {len(self.reference_start)}"
            )

    def __len__(self):
        return len(self.query_start)

    def __getitem__(self, index):
        if isinstance(index, slice):
            positions = np.arange(len(self))[index]
        else:
            positions = np.asarray(index)
            if positions.dtype == bool:
                if positions.shape != (len(self),):
                    raise IndexError(
                        f"a boolean chunk mask must have shape ({len(self)},), "
                        f"got {positions.shape}"
                    )
                positions = np.flatnonzero(positions)
            elif positions.dtype.kind not in "iu" or positions.ndim > 1:
                raise IndexError(
                    "Chunks can be indexed with a slice, a boolean mask or a 1-D integer array"
                )
            positions = np.atleast_1d(positions)
            if positions.size and (positions.min() < -len(self) or positions.max() >= len(self)):
                raise IndexError(f"chunk index out of range for {len(self)} chunks")
        return Chunks(
            self.query_start[positions],
            self.reference_start[positions],
            self.query_size,
            self.reference_size,
            self.n_query,
            self.n_reference,
            self.ref_scale,
        )

    def __repr__(self):
        scale = "" if self.ref_scale == 1 else f", ref_scale={self.ref_scale:g}"
        return (
            f"Chunks(n_chunks={len(self)}, query_size={self.query_size}, "
            f"reference_size={self.reference_size}, n_query={self.n_query}, "
            f"n_reference={self.n_reference}{scale})"
        )

    @property
    def reference_step(self):
        """Constant distance between consecutive reference starts, or None if uneven."""
        steps = np.diff(self.reference_start)
        if steps.size == 0:
            return 0
        return int(steps[0]) if np.all(steps == steps[0]) else None

    def reference_windows(self, reference):
        """The reference frames of every chunk, without copying them.

        Parameters
        ----------
        reference : array-like of shape (n_reference, n_features)
            Reference descriptors in traverse order (memory-mapped arrays stay on disk).

        Returns
        -------
        windows : ndarray of shape (n_chunks, reference_size, n_features) or tuple of ndarray
            A read-only strided view when the reference starts are evenly spaced (always the
            case for ``ref_scale=1``); otherwise a tuple of read-only 2-D views, one per chunk.
            The estimators accept both.
        """
        reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
        if reference.shape[0] != self.n_reference:
            raise ValueError(
                f"reference has {reference.shape[0]} frames but the chunks were made for "
                f"n_reference={self.n_reference}"
            )
        step = self.reference_step
        if step is None:
            views = []
            for start in self.reference_start:
                view = reference[start : start + self.reference_size].view()
                view.setflags(write=False)
                views.append(view)
            return tuple(views)
        first = int(self.reference_start[0]) if len(self) else 0
        row_stride, feature_stride = reference.strides
        return as_strided(
            reference[first:],
            shape=(len(self), self.reference_size, reference.shape[1]),
            strides=(step * row_stride, row_stride, feature_stride),
            writeable=False,
        )


# The window geometry shared by the functions that cut a traverse into chunks.
_GEOMETRY = {"size": [POSITIVE_INT], "step": [POSITIVE_INT], "ref_scale": [POSITIVE_REAL]}


@validate_params(
    {"n_query": [POSITIVE_INT], "n_reference": [POSITIVE_INT, None], **_GEOMETRY},
    prefer_skip_nested_validation=True,
)
def make_chunks(n_query, *, size=75, step=5, n_reference=None, ref_scale=1.0):
    """Cut a traverse pair into overlapping windows (the paper's "chunks").

    Query windows start at ``0, step, 2 * step, ...`` while ``start + size <= n_query``.
    The reference window of a chunk starting at query frame ``s`` is
    ``[floor(s * ref_scale), floor(s * ref_scale) + round(size * ref_scale))``, so
    ``ref_scale`` maps query frames to reference frames when the traverses were sampled
    at different rates; the sweep's sequences follow the same slope.

    Parameters
    ----------
    n_query : int
        Number of query frames.
    size : int, default=75
        Query frames per window: the extent of the coarse position prior, ``m``.
    step : int, default=5
        Distance between consecutive window starts (5 reproduces the paper's Table I).
    n_reference : int, optional
        Number of reference frames; defaults to ``n_query``.
    ref_scale : float, default=1.0
        Reference frames per query frame (recorded in the result's ``ref_scale``).

    Returns
    -------
    chunks : Chunks

    Examples
    --------
    >>> from skvprseq import make_chunks
    >>> chunks = make_chunks(3876, size=75, step=5)
    >>> len(chunks)
    761
    >>> make_chunks(10, size=4, step=3, n_reference=20, ref_scale=2.0).reference_start.tolist()
    [0, 6, 12]
    """
    # Python numbers: numpy's would overflow or round differently in the products below.
    n_query, size, step, ref_scale = int(n_query), int(size), int(step), float(ref_scale)
    n_reference = n_query if n_reference is None else int(n_reference)
    if size > n_query:
        raise ValueError(f"size={size} is larger than the query traverse (n_query={n_query})")
    scaled_size = size * ref_scale
    if not window_fits(size, n_reference, ref_scale):
        largest = largest_size(n_query, n_reference, ref_scale)
        fix = (
            f"pass a smaller size, at most {largest} at this ref_scale"
            if largest
            else "not even one query frame's window fits: pass a smaller ref_scale"
        )
        raise ValueError(
            f"size * ref_scale = {size} * {ref_scale:g} reference frames per window is more than "
            f"the reference traverse (n_reference={n_reference}); {fix}"
        )
    reference_size = round(scaled_size)
    if reference_size < 1:
        raise ValueError(
            f"size * ref_scale must round to at least one reference frame, got {size} * {ref_scale}"
        )
    query_start = np.arange(0, n_query - size + 1, step, dtype=np.int64)
    reference_start = np.array([math.floor(s * ref_scale) for s in query_start], dtype=np.int64)
    last_end = int(reference_start[-1]) + reference_size
    if last_end > n_reference:
        raise ValueError(
            f"the reference window of the chunk at query frame {int(query_start[-1])} ends at "
            f"reference frame {last_end}, outside the reference traverse "
            f"(n_reference={n_reference}); pass a smaller ref_scale or a shorter query traverse"
        )
    return Chunks(
        query_start, reference_start, size, reference_size, n_query, n_reference, ref_scale
    )


def largest_size(n_query, n_reference, ref_scale):
    """The largest window ``size`` that fits both traverses: ``size`` query frames, and
    ``round(size * ref_scale)`` reference frames (0 when not even one frame does).

    Examples
    --------
    >>> from skvprseq.engine._chunks import largest_size
    >>> largest_size(1000, 60, 1.0), largest_size(1000, 60, 2.0), largest_size(50, 60, 1.0)
    (60, 30, 50)
    """
    bound = (n_reference + 0.5) / ref_scale  # inf for a tiny ref_scale: no floor of it
    # The division rounds either way: start one above its floor and step down to the first
    # size whose window make_chunks takes (a step or two at most).
    size = n_query if bound >= n_query else min(n_query, math.floor(bound) + 1)
    while size > 0 and not window_fits(size, n_reference, ref_scale):
        size -= 1
    return size


def window_fits(size, n_reference, ref_scale):
    """Whether ``round(size * ref_scale)`` reference frames fit the reference traverse;
    compared before rounding too, since an overflowing product has no integer to round to."""
    scaled = size * ref_scale
    return scaled <= n_reference + 0.5 and round(scaled) <= n_reference


def _query_starts(n_query, size, step):
    size, step = int(size), int(step)
    if size > n_query:
        raise ValueError(f"size={size} is larger than the query traverse (n_query={n_query})")
    return np.arange(0, n_query - size + 1, step, dtype=np.int64), size


def _centered_windows(query_start, size, centres, n_query, n_reference, reference_size, ref_scale):
    """Chunks whose reference windows of ``reference_size`` frames are centered on ``centres``
    (one per chunk), clipped inside the reference traverse."""
    reference_size = size if reference_size is None else int(reference_size)
    if reference_size > n_reference:
        raise ValueError(
            f"reference_size={reference_size} is larger than the reference traverse "
            f"(n_reference={n_reference})"
        )
    reference_start = np.clip(centres - reference_size // 2, 0, n_reference - reference_size)
    return Chunks(
        query_start,
        reference_start.astype(np.int64),
        size,
        reference_size,
        n_query,
        n_reference,
        float(ref_scale),
    )


@validate_params(
    {
        "ground_truth": ["array-like", "sparse matrix"],
        "reference_size": [POSITIVE_INT, None],
        **_GEOMETRY,
    },
    prefer_skip_nested_validation=True,
)
def chunks_from_ground_truth(ground_truth, *, size=75, step=5, reference_size=None, ref_scale=1.0):
    """Place the windows where the route is, by the ground truth (traverses not aligned).

    Query windows start at ``0, step, 2 * step, ...`` (as :func:`make_chunks`); a chunk's
    reference window of ``reference_size`` frames is centered on ``floor(median)`` of the
    correct references of all correct pairs whose query lies in the chunk, clipped inside the
    reference traverse. A chunk whose queries have no correct reference takes its centre
    interpolated linearly from its neighbours' (held constant beyond the first and last).

    This evaluates what sequences can do where the prior is right; a robot's prior comes
    from its positions (:func:`chunks_from_positions`).

    Parameters
    ----------
    ground_truth : sparse matrix or ndarray of shape (n_query, n_reference)
        Correct matches: a boolean matrix (sparse or dense; for the other forms, convert with
        :func:`as_ground_truth` first). It must hold at least one correct pair.
    size : int, default=75
        Query frames per window.
    step : int, default=5
        Distance between consecutive window starts.
    reference_size : int, optional
        Reference frames per window; by default ``size``.
    ref_scale : float, default=1.0
        Reference frames per query frame, the slope of the sequences (recorded in the
        result; the windows themselves follow the ground truth).

    Returns
    -------
    chunks : Chunks

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import chunks_from_ground_truth, ground_truth_from_tolerance
    >>> truth = ground_truth_from_tolerance(100, 130, tolerance=1)[:, ::-1]  # run backwards
    >>> chunks = chunks_from_ground_truth(truth, size=20, step=40)
    >>> chunks.query_start.tolist(), chunks.reference_start.tolist()
    ([0, 40, 80], [109, 69, 29])
    """
    if not (hasattr(ground_truth, "tocsr") or isinstance(ground_truth, np.ndarray)):
        raise TypeError(
            "ground_truth must be a boolean matrix (sparse or dense) of shape (n_query, "
            f"n_reference), got {type(ground_truth).__name__}; convert other forms with "
            "as_ground_truth(ground_truth, n_query, n_reference)"
        )
    if not hasattr(ground_truth, "tocsr") and ground_truth.ndim != 2:
        raise ValueError(
            f"ground_truth must be a 2-D matrix (n_query, n_reference), got shape "
            f"{ground_truth.shape}"
        )
    n_query, n_reference = ground_truth.shape
    with warnings.catch_warnings():
        # A sparse ground truth is the sweep's to warn about, once.
        warnings.simplefilter("ignore", UserWarning)
        truth = as_ground_truth(ground_truth, n_query, n_reference)
    if truth.nnz == 0:
        raise ValueError(
            "ground_truth holds no correct pair: there is no route to centre the windows on"
        )
    query_start, size = _query_starts(n_query, size, step)
    # Each chunk's correct references, as slices of the CSR arrays (rows are contiguous).
    first = truth.indptr[query_start]
    last = truth.indptr[query_start + size]
    centres = np.full(len(query_start), np.nan)
    for c, (a, b) in enumerate(zip(first.tolist(), last.tolist())):
        if b > a:
            centres[c] = np.floor(np.median(truth.indices[a:b]))
    known = np.flatnonzero(~np.isnan(centres))
    if known.size == 0:
        raise ValueError(
            f"no window of {size} query frames (every {step}) holds a query with a correct "
            "reference in ground_truth: there is no route to centre the windows on"
        )
    centres = np.floor(np.interp(np.arange(len(centres)), known, centres[known])).astype(np.int64)
    return _centered_windows(
        query_start, size, centres, n_query, n_reference, reference_size, ref_scale
    )


@validate_params(
    {
        "query_xy": ["array-like"],
        "reference_xy": ["array-like"],
        "reference_size": [POSITIVE_INT, None],
        **_GEOMETRY,
    },
    prefer_skip_nested_validation=True,
)
def chunks_from_positions(
    query_xy, reference_xy, *, size=75, step=5, reference_size=None, ref_scale=1.0
):
    """Place the windows where the route is, by noisy positions (a GPS or odometry prior).

    As :func:`chunks_from_ground_truth`, with each query's nearest reference frame by
    position (ties to the first) in place of its correct references: a chunk's reference
    window is centered on ``floor(median)`` of its queries' nearest reference frames, clipped
    inside the reference traverse. The nearest frames come from a k-d tree, as in
    :func:`windows_from_positions`.

    Parameters
    ----------
    query_xy : array-like of shape (n_query, n_dims)
        Query positions (e.g. GPS in UTM metres).
    reference_xy : array-like of shape (n_reference, n_dims)
        Reference positions, in the same frame and unit.
    size : int, default=75
        Query frames per window.
    step : int, default=5
        Distance between consecutive window starts.
    reference_size : int, optional
        Reference frames per window; by default ``size``.
    ref_scale : float, default=1.0
        Reference frames per query frame, the slope of the sequences (recorded in the
        result; the windows themselves follow the positions).

    Returns
    -------
    chunks : Chunks

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import chunks_from_positions
    >>> reference_xy = np.c_[np.arange(200.0), np.zeros(200)]  # a frame per metre
    >>> query_xy = np.c_[np.arange(0.0, 200.0, 2.0), np.ones(100)]  # twice as fast
    >>> chunks = chunks_from_positions(query_xy, reference_xy, size=10, step=30, ref_scale=2.0)
    >>> chunks.reference_start.tolist(), chunks.reference_size
    ([4, 64, 124, 184], 10)
    """
    from ._priors import nearest_references

    query_xy, reference_xy = check_positions(query_xy, reference_xy)
    query_start, size = _query_starts(len(query_xy), size, step)
    nearest, _ = nearest_references(query_xy, reference_xy)
    windows = np.lib.stride_tricks.sliding_window_view(nearest, size)[query_start]
    centres = np.floor(np.median(windows, axis=1)).astype(np.int64)
    return _centered_windows(
        query_start, size, centres, len(query_xy), len(reference_xy), reference_size, ref_scale
    )


WINDOWS = ("linear", "ground-truth", "positions")


def chunks_by(windows, n_query, n_reference, ground_truth, query_xy, reference_xy, **geometry):
    """The chunks of ``windows`` ("linear", "ground-truth" or "positions"): placed by the frame
    rates (:func:`make_chunks`), the ground truth or positions; ``geometry`` holds ``size``,
    ``step`` and ``ref_scale``, and the reference windows hold ``round(size * ref_scale)``
    frames whatever places them."""
    if windows not in WINDOWS:
        raise ValueError(f"windows must be one of {WINDOWS}, got {windows!r}")
    if (windows == "positions") != (query_xy is not None or reference_xy is not None):
        raise ValueError(
            "windows='positions' takes query_xy and reference_xy (the traverses' positions), "
            "and only it does"
        )
    if windows == "linear":
        return make_chunks(n_query, n_reference=n_reference, **geometry)
    size, ref_scale = geometry["size"], geometry["ref_scale"]
    reference_size = round(size * ref_scale)
    if windows == "positions":
        return chunks_from_positions(
            query_xy, reference_xy, reference_size=reference_size, **geometry
        )
    return chunks_from_ground_truth(
        as_ground_truth(ground_truth, n_query, n_reference),
        reference_size=reference_size,
        **geometry,
    )
