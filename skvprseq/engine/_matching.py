"""Banded sequence matching: frame similarities on the diagonals a run of windows needs.

A sequence score ``S_L[i, j]`` only ever averages frame similarities ``S[i + k, j + k]`` on
the diagonal ``j - i`` it starts from. So the sweep works in diagonal coordinates: a *band*
``B[a, t] = S[lo + a, lo + a + d0 + t]`` holds, for the query frames ``lo, lo + 1, ...``, the
similarities on the diagonals ``d0 .. d0 + width - 1`` that their chunks' reference windows
reach. Sequence means are running sums down the band's columns, and every chunk's candidate
block is a strided view of the band. Nothing of size ``n_query x n_reference`` is built.
"""

import numpy as np
from numpy.lib.stride_tricks import as_strided

from .._validation import check_finite

METRICS = ("cosine", "euclidean")
ALIGNMENTS = ("centered", "trailing")

# Query frames per matrix product when filling a band: each product computes
# ``TILE_ROWS x (TILE_ROWS + width - 1)`` similarities for ``TILE_ROWS x width`` band cells, so
# a small tile wastes little work on cells off the band while staying large enough for BLAS.
TILE_ROWS = 64


def sequence_offsets(length, alignment):
    """First and last offset ``k`` of a sequence of ``length`` frames, inclusive.

    ``"centered"``: ``-floor(L/2) .. L - 1 - floor(L/2)`` (an even length reaches one frame
    further back than ahead); ``"trailing"``: ``-(L - 1) .. 0``, the causal choice for online use.
    """
    if alignment == "centered":
        return -(length // 2), length - 1 - length // 2
    return -(length - 1), 0


class DescriptorSimilarity:
    """Frame similarities computed on demand from query and reference descriptors.

    ``"cosine"`` is the cosine similarity, ``"euclidean"`` the negative Euclidean distance.
    Rows are read (from memory or a memory map) one band at a time in their own precision
    (float64 stays float64), checked for NaN or inf, and made ready for float32 products by
    :func:`prepare_rows`.
    """

    dtype = np.dtype(np.float32)

    def __init__(self, query, reference, metric):
        self.query = query
        self.reference = reference
        self.metric = metric
        self.n_query, self.n_reference = len(query), len(reference)

    def _rows(self, name, start, stop):
        rows = read_rows(getattr(self, name), start, stop)
        check_finite(rows, name, row_offset=start)
        return rows

    def band(self, lo, hi, d0, width):
        ref_lo = max(0, lo + d0)
        ref_hi = min(self.n_reference, hi + d0 + width - 1)
        query = self._rows("query", lo, hi)
        reference = self._rows("reference", ref_lo, ref_hi)
        scale = None
        if self.metric == "euclidean":
            # Centring on the references close to the band keeps |q|^2 + |r|^2 - 2 q.r from
            # cancelling catastrophically in float32; one scale for both sides keeps the
            # squares in range (see prepare_rows). Any shift near the rows does: float32
            # inputs take the mean rounded to float32, and float32 arithmetic.
            shift = reference.mean(axis=0, dtype=np.float64)
            if query.dtype == reference.dtype == np.float32:
                shift = shift.astype(np.float32)
            query, reference = shift_rows(query, shift), shift_rows(reference, shift)
            scale = common_scale(query, reference)
        query, query_sq = prepare_rows(query, self.metric, scale)
        reference, reference_sq = prepare_rows(reference, self.metric, scale)

        def tile(q0, q1, r0, r1):
            q, r = slice(q0 - lo, q1 - lo), slice(r0 - ref_lo, r1 - ref_lo)
            squared = (None, None) if query_sq is None else (query_sq[q], reference_sq[r])
            return frame_similarity(query[q], reference[r], self.metric, *squared, scale=scale)

        return _band_from_tiles(tile, lo, hi, d0, width, self.n_reference, self.dtype)


def read_rows(array, start, stop):
    """Rows ``start:stop`` of ``array`` as floats: float32 and float64 kept, others as float64."""
    rows = np.asarray(array[start:stop])
    if rows.dtype not in (np.float32, np.float64):
        rows = rows.astype(np.float64)
    return rows


def _power_of_two(magnitude):
    """A power of two near ``magnitude`` (1 for 0): dividing by it is exact in floating point."""
    magnitude = np.asarray(magnitude, dtype=np.float64)
    exponent = np.round(np.log2(np.where(magnitude > 0, magnitude, 1.0)))
    return np.exp2(exponent)


def shift_rows(rows, shift):
    """``rows - shift``, before Euclidean products: distances do not change under a common
    shift, and a shift close to the rows keeps ``|q|^2 + |r|^2 - 2 q.r`` from cancelling in
    float32.

    In float32 when both are float32 (one correctly rounded subtraction, as float64
    arithmetic followed by the cast would give, at half the memory traffic), else in
    float64, so that float64 rows keep their precision until they are cast.
    """
    if rows.dtype == np.float32 and shift.dtype == np.float32:
        return np.subtract(rows, shift)
    return np.subtract(rows, shift, dtype=np.float64)


def narrowed(shift):
    """``shift`` as float32 when that holds it exactly (a float32 query kept in float64),
    so that :func:`shift_rows` of float32 rows stays in float32; else unchanged."""
    narrow = shift.astype(np.float32)
    return narrow if np.array_equal(narrow, shift) else shift


def common_scale(*arrays):
    """The power of two near the largest magnitude of ``arrays`` (shifted rows): the scale of
    the Euclidean arithmetic, shared by both sides of a product."""
    # The largest and the smallest value, without a temporary array of magnitudes.
    top = max(max(float(a.max(initial=0)), -float(a.min(initial=0))) for a in arrays)
    return float(_power_of_two(top))


def prepare_rows(rows, metric, scale=None, *, out=None):
    """Descriptor rows made ready for float32 products in :func:`frame_similarity`.

    Returns ``(prepared, squared)``, float32. ``"cosine"``: each row divided by its norm
    (``squared`` is None); a zero row stays zero. ``"euclidean"``: rows already shifted
    (:func:`shift_rows`), divided by ``scale``, and ``squared`` their squared norms;
    ``scale``, a power of two (by default :func:`common_scale` of these rows), keeps the
    squares inside float32, and :func:`frame_similarity` multiplies it back.

    Both metrics are scale-invariant down to the float32 range: a row is first divided by a
    power of two near its largest magnitude (cosine) or by the common ``scale``
    (euclidean), in the rows' own precision, which changes no rounding; float64 rows are
    shifted and scaled before they are cast. The result goes to ``out`` when given. The
    offline sweep and the online localizer both prepare rows here, so that they share the
    arithmetic.
    """
    if metric == "cosine":
        return _unit_rows(rows, out), None
    scale = common_scale(rows) if scale is None else scale
    if rows.dtype == np.float32:
        centred = rows * np.float32(1.0 / scale)  # a power of two: exact
    else:
        centred = np.asarray(rows / scale, dtype=np.float32)
    if out is not None:
        out[...] = centred
        centred = out
    return centred, np.einsum("ij,ij->i", centred, centred)


# Rows whose float32 norm is below this (squares near float32's smallest numbers) or not
# finite (squares beyond its largest) are rescaled before they are normalized.
_TINY_NORM = 2.0**-60


def _unit_rows(rows, out=None):
    """Each row divided by its norm, in float32; a zero row stays zero.

    Rows whose squares would underflow or overflow in float32 (all float64 rows, and the few
    float32 rows whose norm is tiny or not finite) are first divided by a power of two near
    their largest value, in their own precision: that changes no rounding, so a float64 row
    holding float32 numbers gives the same unit row as its float32 copy.
    """
    if rows.dtype == np.float64:
        magnitude = np.max(np.abs(rows), axis=1, keepdims=True, initial=0)
        rows = (rows / _power_of_two(magnitude)).astype(np.float32)
    norms = np.sqrt(np.einsum("ij,ij->i", rows, rows))
    extreme = ~np.isfinite(norms) | (norms < _TINY_NORM)
    if extreme.any():
        rows = rows.copy()
        magnitude = np.max(np.abs(rows[extreme]), axis=1, keepdims=True, initial=0)
        rows[extreme] /= _power_of_two(magnitude).astype(np.float32)
        norms[extreme] = np.sqrt(np.einsum("ij,ij->i", rows[extreme], rows[extreme]))
    out = np.empty(rows.shape, dtype=np.float32) if out is None else out
    return np.divide(rows, np.where(norms > 0, norms, 1)[:, None], out=out)


def _matmul_dot(query, reference):
    return query @ reference.T


def frame_similarity(
    query, reference, metric, query_sq=None, reference_sq=None, *, scale=None, dot=None
):
    """Frame similarities ``S[i, j]`` of rows prepared by :func:`prepare_rows`.

    ``"cosine"``: the dot products of the unit rows; ``"euclidean"``: ``-sqrt(|q|^2 + |r|^2 -
    2 q.r)`` times the ``scale`` the rows were prepared with. ``dot(query, reference)``
    computes the ``(n_query, n_reference)`` dot products; by default a matrix product.
    """
    products = (dot or _matmul_dot)(query, reference)
    if metric == "cosine":
        return products
    squared = query_sq[:, None] + reference_sq[None, :] - 2 * products
    distance = np.sqrt(np.maximum(squared, 0, out=squared), out=squared)
    if scale is not None and scale != 1:
        distance *= np.float32(scale)
        if not np.isfinite(distance).all():
            raise ValueError(
                "the Euclidean distances between the descriptors exceed the float32 range; "
                "divide the descriptors by a common factor"
            )
    return np.negative(distance, out=distance)


class PrecomputedSimilarity:
    """Frame similarities read from a precomputed ``(n_query, n_reference)`` matrix."""

    def __init__(self, similarity):
        self.similarity = similarity
        self.n_query, self.n_reference = similarity.shape
        self.dtype = np.result_type(similarity.dtype, np.float32)

    def band(self, lo, hi, d0, width):
        def tile(q0, q1, r0, r1):
            values = np.asarray(self.similarity[q0:q1, r0:r1], dtype=self.dtype)
            check_finite(values, "similarity", row_offset=q0)
            return values

        return _band_from_tiles(tile, lo, hi, d0, width, self.n_reference, self.dtype)


def _band_from_tiles(tile, lo, hi, d0, width, n_reference, dtype):
    """Band ``B[a, t] = S[lo + a, lo + a + d0 + t]`` (0 outside the reference traverse).

    ``tile(q0, q1, r0, r1)`` returns the similarities ``S[q0:q1, r0:r1]``.
    """
    band = np.zeros((hi - lo, width), dtype=dtype)
    for q0 in range(lo, hi, TILE_ROWS):
        q1 = min(q0 + TILE_ROWS, hi)
        # Column u of ``padded`` is reference q0 + d0 + u, so row a's band is padded[a, a:a+width].
        padded = np.zeros((q1 - q0, q1 - q0 + width - 1), dtype=dtype)
        r0, r1 = max(0, q0 + d0), min(n_reference, q1 - 1 + d0 + width)
        if r0 < r1:
            padded[:, r0 - (q0 + d0) : r1 - (q0 + d0)] = tile(q0, q1, r0, r1)
        row_stride, col_stride = padded.strides
        band[q0 - lo : q1 - lo] = as_strided(
            padded, shape=(q1 - q0, width), strides=(row_stride + col_stride, col_stride)
        )
    return band


def valid_cells(lo, hi, d0, width, n_reference):
    """Mask of the band cells whose reference frame lies inside the reference traverse."""
    reference = np.arange(lo, hi)[:, None] + d0 + np.arange(width)
    return (reference >= 0) & (reference < n_reference)


def sequence_scores(band, valid, first_row, n_rows, offsets):
    """Sequence means ``S_L`` of the band rows ``first_row : first_row + n_rows`` for each length.

    ``offsets`` lists the inclusive ``(first, last)`` offsets of each length, for lengths in
    increasing order, so each offset range contains the previous one and every length only
    adds the terms its predecessor lacks. A term whose query or reference frame falls outside
    the traverses is dropped, not zero-padded: the band holds only rows inside the query
    traverse, and ``valid`` masks its cells outside the reference traverse (where the band is 0).
    Sums run in float64; a length-1 score is the frame similarity itself, bit for bit.
    """
    width = band.shape[1]
    total = np.zeros((n_rows, width), dtype=np.float64)
    n_terms = np.zeros((n_rows, width), dtype=np.int32)
    scores = np.empty((len(offsets), n_rows, width), dtype=band.dtype)
    added_first, added_last = 0, -1
    for index, (first, last) in enumerate(offsets):
        new_offsets = [
            *range(first, min(added_first, last + 1)),
            *range(max(added_last + 1, first), last + 1),
        ]
        for offset in new_offsets:
            # Candidate row a reads band row first_row + a + offset, when that row exists.
            a_lo = max(0, -(first_row + offset))
            a_hi = min(n_rows, band.shape[0] - (first_row + offset))
            if a_lo >= a_hi:
                continue
            rows = slice(first_row + offset + a_lo, first_row + offset + a_hi)
            total[a_lo:a_hi] += band[rows]
            n_terms[a_lo:a_hi] += valid[rows]
        added_first, added_last = min(added_first, first), max(added_last, last)
        # Cells off the reference traverse have no valid term; they are never candidates.
        np.divide(total, np.maximum(n_terms, 1), out=scores[index], casting="same_kind")
    return scores


def _candidate_windows(scores, row_offset, col_offset, query_size, reference_size):
    """Each chunk's candidate block, as read-only strided views of ``scores``.

    Chunk ``c``'s block ``scores[:, row_offset[c] + a, col_offset[c] + t - a]`` (``a`` its
    query, ``t`` its reference frame) is a strided view. Yields ``(chunks, view)``: one view
    of shape ``(n_lengths, n_chunks, query_size, reference_size)`` for all chunks when they
    are evenly spaced in the band, else one ``(n_lengths, 1, ...)`` view per chunk.
    """
    n_lengths, _, width = scores.shape
    length_stride, row_stride, col_stride = scores.strides
    window_strides = (row_stride - col_stride, col_stride)
    base = row_offset * width + col_offset
    chunk_steps = np.diff(base)
    window_shape = (query_size, reference_size)
    flat = scores.reshape(-1)
    if chunk_steps.size == 0 or np.all(chunk_steps == chunk_steps[0]):
        chunk_stride = int(chunk_steps[0]) * col_stride if chunk_steps.size else 0
        yield (
            slice(None),
            as_strided(
                flat[base[0] :],
                shape=(n_lengths, len(base), *window_shape),
                strides=(length_stride, chunk_stride, *window_strides),
                writeable=False,
            ),
        )
        return
    for chunk, start in enumerate(base):
        yield (
            slice(chunk, chunk + 1),
            as_strided(
                flat[start:],
                shape=(n_lengths, 1, *window_shape),
                strides=(length_stride, 0, *window_strides),
                writeable=False,
            ),
        )


def _best_and_strength(windows, exclusion):
    """Best candidate of each window, and its score minus the best score farther than
    ``exclusion`` candidates from it (``+inf`` where every candidate lies that close).

    One length at a time: its windows are copied once, contiguous and small enough to stay
    in cache, and the argmax, the best score and the masked maximum all read that copy.
    """
    n_lengths, n_chunks, query_size, n_candidates = windows.shape
    best = np.empty(windows.shape[:-1], dtype=np.intp)
    strength = np.empty(windows.shape[:-1], dtype=np.float32)
    near = np.arange(-exclusion, exclusion + 1)
    starts = np.arange(n_chunks * query_size) * n_candidates
    for index in range(n_lengths):
        others = np.array(windows[index]).reshape(-1, n_candidates)
        chosen = others.argmax(axis=-1)
        best[index] = chosen.reshape(n_chunks, query_size)
        flat = others.reshape(-1)
        best_score = flat[starts + chosen]
        # Mask around each best candidate by flat indexing (several times faster than
        # put_along_axis).
        flat[(starts[:, None] + np.clip(chosen[:, None] + near, 0, n_candidates - 1))] = -np.inf
        strength[index] = (best_score - others.max(axis=-1)).reshape(n_chunks, query_size)
    return best, strength


def window_best(scores, row_offset, col_offset, query_size, reference_size, exclusion=None):
    """Best candidate ``t`` of each chunk's reference window, for each length and query.

    Ties go to the smallest ``t``. Returns an int array of shape ``(n_lengths, n_chunks,
    query_size)`` and, when ``exclusion`` is an int, the float32 hypothesis strength of
    each best candidate (see :func:`_best_and_strength`), of the same shape.
    """
    n_chunks = len(row_offset)
    best = np.empty((scores.shape[0], n_chunks, query_size), dtype=np.intp)
    strength = None if exclusion is None else np.empty(best.shape, dtype=np.float32)
    for chunks, windows in _candidate_windows(
        scores, row_offset, col_offset, query_size, reference_size
    ):
        if exclusion is None:
            best[:, chunks] = windows.argmax(axis=-1)
        else:
            best[:, chunks], strength[:, chunks] = _best_and_strength(windows, exclusion)
    return best, strength


def ground_truth_band(ground_truth, lo, hi, d0, width):
    """Ground truth in band coordinates: ``G[a, t] = ground_truth[lo + a, lo + a + d0 + t]``."""
    rows = ground_truth[lo:hi]
    row_of_entry = np.repeat(np.arange(hi - lo), np.diff(rows.indptr))
    column = rows.indices - (row_of_entry + lo) - d0
    inside = (column >= 0) & (column < width)
    band = np.zeros((hi - lo, width), dtype=bool)
    band[row_of_entry[inside], column[inside]] = True
    return band


def plan_blocks(query_start, reference_start, query_size, reference_size, max_chunks, max_width):
    """Split chunks (sorted by query start) into runs whose band stays small.

    A run grows while it holds at most ``max_chunks`` chunks and its band, which spans the
    diagonals ``min(r - s) - (query_size - 1) .. max(r - s) + reference_size - 1``, is at most
    ``max_width`` wide (the band drifts when reference and query are sampled at different rates).
    Yields ``(first, stop)`` index ranges.
    """
    lag = reference_start - query_start
    first = 0
    while first < len(lag):
        stop = first + 1
        low = high = lag[first]
        while stop < len(lag) and stop - first < max_chunks:
            low, high = min(low, lag[stop]), max(high, lag[stop])
            if high - low + query_size + reference_size - 1 > max_width:
                break
            stop += 1
        yield first, stop
        first = stop
