"""Sequence scores: the mean frame similarity along each candidate's trajectory, best over the
velocities searched, for every length of the grid at once.

A sequence of length ``L`` pairs query frame ``i + k`` with reference frame ``j +
floor(ref_scale * v * k + 0.5)`` for its offsets ``k`` (:func:`sequence_offsets`); with one
velocity ``v = 1`` and ``ref_scale = 1`` that is the diagonal ``j + k``. A :class:`SequencePlan`
lists the terms each length adds to the one before, in the order they are summed, and both
the sweep's batched form (:func:`band_scores`, over a band of many query frames) and the
online localizer's single-row form (:func:`stacked_scores`) sum them in that order, in
float64, and take the mean in float32, so that they agree to the last bit.
"""

from dataclasses import dataclass

import numpy as np

from .._constraints import POSITIVE_REAL
from .._validation import check_value

ALIGNMENTS = ("centered", "trailing")


def sequence_offsets(length, alignment):
    """First and last offset ``k`` of a sequence of ``length`` frames, inclusive.

    ``"centered"``: ``-floor(L/2) .. L - 1 - floor(L/2)`` (an even length reaches one frame
    further back than ahead); ``"trailing"``: ``-(L - 1) .. 0``, the causal choice for online use.
    """
    if alignment == "centered":
        return -(length // 2), length - 1 - length // 2
    return -(length - 1), 0


def sequence_frames(queries, lengths, alignment, n_query):
    """How many query frames each sequence really holds: its offsets (:func:`sequence_offsets`)
    whose query frame ``queries + k`` lies inside the traverse of ``n_query`` frames.

    Returns an int array of shape ``queries.shape + (len(lengths),)``; it equals the length
    except near the traverse's ends (the start only, for trailing sequences).

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq.engine._sequences import sequence_frames
    >>> sequence_frames(np.arange(4), np.array([1, 3, 5]), "trailing", 100)
    array([[1, 1, 1],
           [1, 2, 2],
           [1, 3, 3],
           [1, 3, 4]])
    """
    first, last = np.array([sequence_offsets(int(L), alignment) for L in lengths]).T
    queries = np.asarray(queries)[..., None]
    lo = np.maximum(queries + first, 0)
    hi = np.minimum(queries + last, n_query - 1)
    return np.maximum(hi - lo + 1, 0)


def check_velocities(velocities):
    """Velocities as a float64 array of distinct, finite, positive numbers."""
    if isinstance(velocities, (int, float, np.number)) and not isinstance(velocities, bool):
        velocities = [velocities]
    try:
        if isinstance(velocities, (str, bytes)):
            raise TypeError
        values = list(velocities)
    except TypeError:
        raise TypeError(
            f"velocities must be a sequence of positive numbers, got {velocities!r}"
        ) from None
    if not values:
        raise ValueError("velocities must hold at least one velocity, got none")
    values = np.array(
        [check_value(v, POSITIVE_REAL, "each of velocities") for v in values], dtype=np.float64
    )
    if len(np.unique(values)) < len(values):
        raise ValueError(f"velocities must not repeat a value, got {values.tolist()}")
    return values


@dataclass(frozen=True, eq=False)
class SequencePlan:
    """The terms of every sequence of a length grid, in the order they are summed.

    Lengths are increasing and each length's offsets contain the previous length's, so a
    length only adds the offsets its predecessor lacks: ``increments[l]`` holds them.
    ``steps[l]`` holds, for each slope ``s = ref_scale * v`` and each of those offsets ``k``,
    the reference step ``floor(s * k + 0.5)``.

    Build it with :meth:`build`.
    """

    lengths: np.ndarray
    alignment: str
    slopes: np.ndarray
    increments: tuple
    steps: tuple

    @classmethod
    def build(cls, lengths, alignment, velocities=(1.0,), ref_scale=1.0):
        """The plan of ``lengths`` (checked, increasing) at the slopes ``ref_scale * v``."""
        slopes = np.asarray(velocities, dtype=np.float64) * float(ref_scale)
        increments, steps = [], []
        added_first, added_last = 0, -1
        for length in lengths:
            first, last = sequence_offsets(int(length), alignment)
            new = np.array(
                [
                    *range(first, min(added_first, last + 1)),
                    *range(max(added_last + 1, first), last + 1),
                ],
                dtype=np.int64,
            )
            added_first, added_last = min(added_first, first), max(added_last, last)
            increments.append(new)
            steps.append(np.floor(slopes[:, None] * new[None, :] + 0.5).astype(np.int64))
        return cls(np.asarray(lengths), alignment, slopes, tuple(increments), tuple(steps))

    @property
    def n_slopes(self):
        return len(self.slopes)

    @property
    def query_reach(self):
        """``(behind, ahead)``: the query frames the longest sequence reaches back and ahead."""
        offsets = np.concatenate(self.increments)
        return int(max(0, -offsets.min())), int(max(0, offsets.max()))

    @property
    def diagonal_reach(self):
        """``(left, right)``: how far the trajectories leave the diagonal of their first term,
        in reference frames (``max(0, -min(step - k))``, ``max(0, max(step - k))``)."""
        return self.reach(skew=1)

    def reach(self, skew):
        """``(left, right)``: how far the trajectories reach, in the columns of a band of
        ``skew`` (1: diagonals, :attr:`diagonal_reach`; 0: reference frames), from their
        first term's column."""
        drift = np.concatenate(
            [step - skew * k for step, k in zip(self.steps, self.increments)], axis=1
        )
        return int(max(0, -drift.min())), int(max(0, drift.max()))

    def terms(self):
        """``(length index, offset k, reference steps per slope)`` in summation order."""
        for index, (offsets, steps) in enumerate(zip(self.increments, self.steps)):
            for position, offset in enumerate(offsets):
                yield index, int(offset), steps[:, position]


def band_scores(band, valid, first_row, n_rows, plan, margin, skew=1):
    """Sequence scores of the band rows ``first_row : first_row + n_rows``, for each length.

    Parameters
    ----------
    band : ndarray of shape (n_band_rows, left + width + right)
        Frame similarities: ``band[a, u]`` is ``S[q, skew * q + d0 - left + u]`` for the query
        frame ``q`` of row ``a`` (``skew=1``: diagonal coordinates; ``skew=0``: reference
        frames), 0 outside the reference traverse.
    valid : ndarray of bool, same shape
        The cells whose reference frame lies inside the reference traverse.
    first_row, n_rows : int
        The candidate rows.
    plan : SequencePlan
    margin : (int, int)
        ``(left, right)``, at least the plan's :meth:`~SequencePlan.reach` for ``skew``: the
        band's extra columns on each side of the ``width`` candidate columns.
    skew : {1, 0}, default=1
        The band's coordinates: a term at offset ``k`` with reference step ``r`` reads the
        band ``k`` rows down and ``r - skew * k`` columns across.

    Returns
    -------
    scores : ndarray of float32, shape (n_lengths, n_rows, width)
        ``scores[l, a, t]``: the best over the slopes of the mean of the valid terms of the
        trajectory starting at candidate ``(first_row + a, left + t)``. A term whose query or
        reference frame falls outside the traverses is dropped, not zero-padded (the band
        holds only rows inside the query traverse, and ``valid`` masks the rest); a
        length-1 score is the frame similarity itself, bit for bit.
    """
    left, right = margin
    width = band.shape[1] - left - right
    total = np.zeros((plan.n_slopes, n_rows, width), dtype=np.float64)
    # Where every term of every candidate lies inside both traverses, a length's number of
    # terms is the same for every cell: no count to keep.
    offsets = np.concatenate(plan.increments)
    complete = (
        valid.all()
        and first_row + offsets.min() >= 0
        and first_row + n_rows + offsets.max() <= band.shape[0]
    )
    n_terms = None if complete else np.zeros((plan.n_slopes, n_rows, width), dtype=np.int32)
    n_added = 0
    scores = np.empty((len(plan.lengths), n_rows, width), dtype=band.dtype)
    per_slope = np.empty((n_rows, width), dtype=band.dtype)
    terms = iter(plan.terms())
    pending = next(terms, None)
    for index in range(len(plan.lengths)):
        while pending is not None and pending[0] == index:
            _, offset, steps = pending
            # Candidate row a reads band row first_row + a + offset, when that row exists.
            a_lo = max(0, -(first_row + offset))
            a_hi = min(n_rows, band.shape[0] - (first_row + offset))
            if a_lo < a_hi:
                rows = slice(first_row + offset + a_lo, first_row + offset + a_hi)
                for slope, step in enumerate(steps.tolist()):
                    shift = left + step - skew * offset
                    columns = slice(shift, shift + width)
                    total[slope, a_lo:a_hi] += band[rows, columns]
                    if n_terms is not None:
                        n_terms[slope, a_lo:a_hi] += valid[rows, columns]
            n_added += 1
            pending = next(terms, None)
        # Cells off the reference traverse have no valid term; they are never candidates.
        for slope in range(plan.n_slopes):
            count = n_added if n_terms is None else np.maximum(n_terms[slope], 1)
            out = scores[index] if slope == 0 else per_slope
            np.divide(total[slope], count, out=out, casting="same_kind")
            if slope:
                np.maximum(scores[index], per_slope, out=scores[index])
    return scores


def stacked_scores(values, valid, plan, n_lengths=None):
    """Sequence scores of one query frame's candidates, from its terms stacked in plan order.

    The single-row form of :func:`band_scores`, for the online localizer.

    Parameters
    ----------
    values : ndarray of float32, shape (n_terms, n_slopes, n_candidates)
        The frame similarity of each term of :meth:`SequencePlan.terms` (in that order, the
        terms of the first ``n_lengths`` lengths), for each slope and candidate; 0 where the
        term is not valid.
    valid : ndarray of bool, same shape, or None
        The terms whose query and reference frames lie inside the traverses (None: all).
    plan : SequencePlan
    n_lengths : int, optional
        Score the first ``n_lengths`` lengths of the plan (all by default).

    Returns
    -------
    scores : ndarray of float32, shape (n_lengths, n_candidates)
    """
    n_lengths = len(plan.lengths) if n_lengths is None else n_lengths
    counts = np.cumsum([len(offsets) for offsets in plan.increments[:n_lengths]])
    # A running sum in float64, in plan order: the same additions as band_scores makes.
    total = np.cumsum(values, axis=0, dtype=np.float64)[counts - 1]
    if valid is None:
        n_terms = counts[:, None, None]
    else:
        n_terms = np.maximum(np.cumsum(valid, axis=0, dtype=np.int32)[counts - 1], 1)
    means = np.divide(total, n_terms).astype(values.dtype)
    return means.max(axis=1)
