"""Chunks: the overlapping coarse-position-prior windows a traverse pair is cut into."""

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import as_strided

from .._validation import check_int, check_numeric_array, check_real, read_only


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

    def __post_init__(self):
        for name in ("query_size", "reference_size", "n_query", "n_reference"):
            object.__setattr__(self, name, check_int(getattr(self, name), name, minimum=1))
        ref_scale = check_real(self.ref_scale, "ref_scale", low=0.0, low_open=True)
        object.__setattr__(self, "ref_scale", ref_scale)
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
    n_query = check_int(n_query, "n_query", minimum=1)
    size = check_int(size, "size", minimum=1)
    step = check_int(step, "step", minimum=1)
    n_reference = (
        n_query if n_reference is None else check_int(n_reference, "n_reference", minimum=1)
    )
    ref_scale = check_real(ref_scale, "ref_scale", low=0.0, low_open=True)
    if size > n_query:
        raise ValueError(f"size={size} is larger than the query traverse (n_query={n_query})")
    scaled_size = size * ref_scale
    if not scaled_size <= n_reference + 0.5:
        # Also before rounding: an overflowing product has no integer to round to.
        raise ValueError(
            f"size * ref_scale = {size} * {ref_scale:g} reference frames per window is more than "
            f"the reference traverse (n_reference={n_reference}); pass a smaller ref_scale"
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
