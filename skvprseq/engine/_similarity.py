"""Frame similarities ``S[i, j]``: the arithmetic of each metric, shared by the sweep's bands and
the online localizer's rows, and the sources a sweep reads them from.

Both callers go through :func:`prepare_pair` and :meth:`PreparedPair.similarity`, so that a
frame similarity is computed by one rule wherever it is needed: rows read in their own
precision, made ready for a float32 product (cosine: unit rows; Euclidean: rows centered on the
references of the call and scaled by a common power of two), and identical reference rows
scored identically, so that their exact ties go to the smallest index.
"""

import threading
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import as_strided

from .._validation import check_finite

METRICS = ("cosine", "euclidean")

# Query frames per matrix product when filling a band: each product computes
# ``TILE_ROWS x (TILE_ROWS + width - 1)`` similarities for ``TILE_ROWS x width`` band cells, so
# a small tile wastes little work on cells off the band while staying large enough for BLAS.
TILE_ROWS = 64


def read_rows(array, start, stop):
    """Rows ``start:stop`` of ``array`` as C-contiguous floats (float32 and float64 kept, other
    dtypes as float64): a matrix product rounds by memory layout, so one layout for all."""
    rows = np.ascontiguousarray(array[start:stop])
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


def common_scale(*arrays):
    """The power of two near the largest magnitude of ``arrays`` (shifted rows): the scale of
    the Euclidean arithmetic, shared by both sides of a product."""
    # The largest and the smallest value, without a temporary array of magnitudes.
    top = max(max(float(a.max(initial=0)), -float(a.min(initial=0))) for a in arrays)
    return float(_power_of_two(top))


def prepare_rows(rows, metric, scale=None):
    """Descriptor rows made ready for float32 products in :meth:`PreparedPair.similarity`.

    Returns ``(prepared, squared)``, float32. ``"cosine"``: each row divided by its norm
    (``squared`` is None); a zero row stays zero. ``"euclidean"``: rows already shifted
    (:func:`shift_rows`), divided by ``scale``, and ``squared`` their squared norms;
    ``scale``, a power of two (by default :func:`common_scale` of these rows), keeps the
    squares inside float32, and the product multiplies it back.

    Both metrics are scale-invariant down to the float32 range: a row is first divided by a
    power of two near its largest magnitude (cosine) or by the common ``scale``
    (euclidean), in the rows' own precision, which changes no rounding; float64 rows are
    shifted and scaled before they are cast.
    """
    if metric == "cosine":
        return unit_rows(rows), None
    scale = common_scale(rows) if scale is None else scale
    if rows.dtype == np.float32:
        centered = rows * np.float32(1.0 / scale)  # a power of two: exact
    else:
        centered = np.asarray(rows / scale, dtype=np.float32)
    return centered, np.einsum("ij,ij->i", centered, centered)


# Rows whose float32 norm is below this (squares near float32's smallest numbers) or not
# finite (squares beyond its largest) are rescaled before they are normalized.
_TINY_NORM = 2.0**-60


def unit_rows(rows):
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
    return np.divide(rows, np.where(norms > 0, norms, 1)[:, None], dtype=np.float32)


# Columns compared first when looking for identical rows: rows that differ in none of them
# are then compared whole.
_SAMPLED_COLUMNS = 16


def _row_keys(rows):
    """Each row of a 2-D array as one opaque value, for np.unique."""
    rows = np.ascontiguousarray(rows)
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()


def sampled_keys(rows):
    """Keys of a few sampled columns of each row: rows with different keys differ."""
    n_features = rows.shape[1]
    columns = np.unique(np.linspace(0, n_features - 1, _SAMPLED_COLUMNS).astype(np.intp))
    return _row_keys(rows[:, columns])


def first_copies(rows, keys=None):
    """For each row, the index of the first row identical to it (bit for bit), or None when
    all rows differ.

    Rows are first told apart by a few sampled columns (``keys``, :func:`sampled_keys` of the
    rows when not given); only rows that agree on all of them (rare, unless the traverse
    holds repeated frames) are compared whole.
    """
    n_rows = len(rows)
    if n_rows < 2:
        return None
    keys = sampled_keys(rows) if keys is None else keys
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    if len(first) == n_rows:
        return None
    inverse = inverse.ravel()
    shared = np.flatnonzero(np.bincount(inverse)[inverse] > 1)
    _, first_shared, inverse_shared = np.unique(
        _row_keys(rows[shared]), return_index=True, return_inverse=True
    )
    canonical = np.arange(n_rows)
    canonical[shared] = shared[first_shared[inverse_shared.ravel()]]
    return None if len(first_shared) == len(shared) else canonical


@dataclass(frozen=True, eq=False)
class PreparedPair:
    """Query and reference rows made ready for float32 products under one metric.

    Build it with :func:`prepare_pair`; :meth:`similarity` gives ``S`` of any of their rows.
    """

    metric: str
    query: np.ndarray
    reference: np.ndarray
    query_sq: np.ndarray | None
    reference_sq: np.ndarray | None
    scale: float | None
    # For each reference row, the first identical one (None: all differ).
    canonical: np.ndarray | None

    def similarity(self, query=slice(None), reference=slice(None)):
        """``S`` of the query rows ``query`` and reference rows ``reference`` (slices), float32.

        ``"cosine"``: the dot products of the unit rows; ``"euclidean"``: ``-sqrt(|q|^2 +
        |r|^2 - 2 q.r)`` times the scale the rows were prepared with. Identical reference rows
        get identical columns (a matrix product may round them differently by position).
        """
        products = self.query[query] @ self.reference[reference].T
        if self.metric == "cosine":
            values = products
        else:
            squared = self.query_sq[query][:, None] + self.reference_sq[reference][None, :]
            squared -= 2 * products
            values = np.sqrt(np.maximum(squared, 0, out=squared), out=squared)
            if self.scale != 1:
                with np.errstate(over="ignore"):  # checked on the next line
                    values *= np.float32(self.scale)
                if not np.isfinite(values).all():
                    raise ValueError(
                        "the Euclidean distances between the descriptors exceed the float32 "
                        "range; divide the descriptors by a common factor"
                    )
            np.negative(values, out=values)
        if self.canonical is not None:
            # Each column takes the value of the first identical column of this call.
            _, first, inverse = np.unique(
                self.canonical[reference], return_index=True, return_inverse=True
            )
            source = first[inverse.ravel()]
            copies = np.flatnonzero(source != np.arange(len(source)))
            values[:, copies] = values[:, source[copies]]
        return values


def prepare_pair(query, reference, metric, *, canonical=False, unit_reference=None):
    """Query and reference rows (as :func:`read_rows` gives them) ready for products.

    ``"euclidean"``: both sides are shifted by the mean of the reference rows (in float32 for
    float32 rows), which keeps ``|q|^2 + |r|^2 - 2 q.r`` from cancelling, and scaled by one
    power of two (:func:`common_scale`), which keeps the squares in range. ``"cosine"``: unit
    rows; ``unit_reference`` gives the reference's when they were prepared before (a unit
    row depends on its own row only). ``canonical``: the first copy of each reference row
    (:func:`first_copies`), when already known (False: find it here).
    """
    if canonical is False:
        canonical = first_copies(reference)
    if unit_reference is not None:
        return PreparedPair(metric, unit_rows(query), unit_reference, None, None, None, canonical)
    scale = None
    if metric == "euclidean":
        shift = reference.mean(axis=0, dtype=np.float64)
        if query.dtype == reference.dtype == np.float32:
            shift = shift.astype(np.float32)
        query, reference = shift_rows(query, shift), shift_rows(reference, shift)
        scale = common_scale(query, reference)
    prepared_query, query_sq = prepare_rows(query, metric, scale)
    prepared_reference, reference_sq = prepare_rows(reference, metric, scale)
    if canonical is not None:
        # Identical rows prepared identically, whatever a reduction's rounding by position.
        prepared_reference[...] = prepared_reference[canonical]
        if reference_sq is not None:
            reference_sq[...] = reference_sq[canonical]
    return PreparedPair(
        metric, prepared_query, prepared_reference, query_sq, reference_sq, scale, canonical
    )


class DescriptorSimilarity:
    """Frame similarities computed on demand from query and reference descriptors.

    ``"cosine"`` is the cosine similarity, ``"euclidean"`` the negative Euclidean distance.
    Rows are read (from memory or a memory map) one band at a time in their own precision,
    checked for NaN or inf, and prepared once per band by :func:`prepare_pair`. Degenerate
    (constant) rows met on the way are collected in ``degenerate``, for
    :meth:`warn_degenerate`.
    """

    dtype = np.dtype(np.float32)

    def __init__(self, query, reference, metric):
        self.query = query
        self.reference = reference
        self.metric = metric
        self.n_query, self.n_reference = len(query), len(reference)
        self.degenerate = {"query": set(), "reference": set()}
        self._lock = threading.Lock()  # bands may be read in parallel threads
        # The reference rows of the last band, read, checked and prepared: the blocks of a
        # global search all need every reference frame. (Threads may race to replace it;
        # each computes the same thing.)
        self._last_references = (None, None)

    def _rows(self, name, start, stop):
        rows = read_rows(getattr(self, name), start, stop)
        check_finite(rows, name, row_offset=start)
        blank = np.flatnonzero(degenerate_rows(rows))
        if blank.size:
            with self._lock:
                self.degenerate[name].update((blank + start).tolist())
        return rows

    def warn_degenerate(self):
        """Warn, once, of the degenerate frames met."""
        found = {name: sorted(frames) for name, frames in self.degenerate.items() if frames}
        if found:
            # Past this method, sequence_sweep and its validate_params wrapper.
            warn_degenerate(found, self.metric, stacklevel=5)

    def band(self, lo, hi, d0, width, skew=1):
        """The band ``B[a, t] = S[lo + a, skew * (lo + a) + d0 + t]`` (0 outside the reference
        traverse): ``skew=1`` holds diagonals, ``skew=0`` reference frames."""
        ref_lo = max(0, skew * lo + d0)
        ref_hi = min(self.n_reference, skew * (hi - 1) + d0 + width)
        if ref_lo >= ref_hi:
            return np.zeros((hi - lo, width), dtype=self.dtype)
        key, prepared = self._last_references
        if key != (ref_lo, ref_hi):
            references = self._rows("reference", ref_lo, ref_hi)
            canonical = first_copies(references)
            # A unit row depends on its row alone: prepared once for the blocks that share it.
            unit = unit_rows(references) if self.metric == "cosine" else None
            prepared = (references, canonical, unit)
            self._last_references = ((ref_lo, ref_hi), prepared)
        references, canonical, unit = prepared
        pair = prepare_pair(
            self._rows("query", lo, hi),
            references,
            self.metric,
            canonical=canonical,
            unit_reference=unit,
        )

        def tile(q0, q1, r0, r1):
            return pair.similarity(slice(q0 - lo, q1 - lo), slice(r0 - ref_lo, r1 - ref_lo))

        return _band_from_tiles(tile, lo, hi, d0, width, self.n_reference, self.dtype, skew)


class PrecomputedSimilarity:
    """Frame similarities read from a precomputed ``(n_query, n_reference)`` matrix."""

    def __init__(self, similarity):
        self.similarity = similarity
        self.n_query, self.n_reference = similarity.shape
        self.dtype = np.result_type(similarity.dtype, np.float32)

    def band(self, lo, hi, d0, width, skew=1):
        """The band ``B[a, t] = S[lo + a, skew * (lo + a) + d0 + t]`` (0 outside the reference
        traverse)."""

        def tile(q0, q1, r0, r1):
            values = np.asarray(self.similarity[q0:q1, r0:r1], dtype=self.dtype)
            check_finite(values, "similarity", row_offset=q0)
            return values

        return _band_from_tiles(tile, lo, hi, d0, width, self.n_reference, self.dtype, skew)


def _band_from_tiles(tile, lo, hi, d0, width, n_reference, dtype, skew=1):
    """Band ``B[a, t] = S[lo + a, skew * (lo + a) + d0 + t]`` (0 outside the reference
    traverse).

    ``tile(q0, q1, r0, r1)`` returns the similarities ``S[q0:q1, r0:r1]``; every row of the
    band comes from one call, so a query's candidates are all computed together.
    """
    band = np.zeros((hi - lo, width), dtype=dtype)
    # A band of reference frames is a plain block of S: one product (small tiles only save
    # work on the cells a diagonal band skips).
    rows_per_tile = TILE_ROWS if skew else max(1, hi - lo)
    for q0 in range(lo, hi, rows_per_tile):
        q1 = min(q0 + rows_per_tile, hi)
        # Column u of ``padded`` is reference skew * q0 + d0 + u, so row a's band is
        # padded[a, skew * a : skew * a + width].
        first = skew * q0 + d0
        padded = np.zeros((q1 - q0, skew * (q1 - q0 - 1) + width), dtype=dtype)
        r0, r1 = max(0, first), min(n_reference, first + padded.shape[1])
        if r0 < r1:
            padded[:, r0 - first : r1 - first] = tile(q0, q1, r0, r1)
        row_stride, col_stride = padded.strides
        band[q0 - lo : q1 - lo] = as_strided(
            padded, shape=(q1 - q0, width), strides=(row_stride + skew * col_stride, col_stride)
        )
    return band


def valid_cells(lo, hi, d0, width, n_reference, skew=1):
    """Mask of the band cells whose reference frame lies inside the reference traverse."""
    reference = skew * np.arange(lo, hi)[:, None] + d0 + np.arange(width)
    return (reference >= 0) & (reference < n_reference)


def degenerate_rows(rows):
    """Mask of the rows that are constant (zero rows included): such a descriptor, a black or
    blank frame, carries no appearance."""
    return rows.max(axis=1, initial=-np.inf) == rows.min(axis=1, initial=np.inf)


def warn_degenerate(frames, metric, *, streaming=False, stacklevel=4):
    """Warn that traverses hold degenerate (constant) frames: ``frames`` maps a traverse's
    name to the frames' indices (sorted); ``stacklevel`` counts from this function to the
    user's call."""
    parts = []
    for name, indices in frames.items():
        first = ", ".join(str(int(i)) for i in indices[:5]) + (", ..." if len(indices) > 5 else "")
        if streaming:
            parts.append(f"{name} frame {first} is constant (blank)")
        else:
            parts.append(f"{len(indices)} {name} frames are constant (blank): {first}")
    effect = "they tell no place apart"
    if metric == "euclidean":
        effect += (
            ", and with the Euclidean distance they lie close to every frame and attract matches"
        )
    warnings.warn(
        f"{'; '.join(parts)}: {effect}; drop them or describe them differently",
        UserWarning,
        stacklevel=stacklevel,
    )


class ReferenceRows:
    """The reference descriptors for a localizer, which compares one query frame at a time
    with moving ranges of reference frames: rows read once into a sliding buffer, checked
    there (NaN and inf refused, constant frames reported to ``on_degenerate``) and, for the
    cosine, normalized there, so that a step prepares nothing it prepared before.
    """

    def __init__(self, reference, metric, on_degenerate):
        self.reference, self.metric, self.on_degenerate = reference, metric, on_degenerate
        self.n_reference, n_features = reference.shape
        self._lo = self._hi = 0  # the buffer holds the rows _lo .. _hi - 1
        self._non_finite = False  # a row holding NaN or inf was read
        self._repeats = False
        self._rows = np.zeros((0, n_features), dtype=np.float32)
        self._unit = np.zeros((0, n_features), dtype=np.float32)
        self._keys = sampled_keys(self._rows)

    def similarity(self, query, lo, hi):
        """``S`` of one query row (as :func:`read_rows` gives it) and the references
        ``lo .. hi - 1``, float32, by :func:`prepare_pair`'s arithmetic."""
        self._cover(lo, hi)
        part = slice(lo - self._lo, hi - self._lo)
        if self._non_finite:
            # Rows read ahead are refused only when a window reaches them.
            check_finite(self._rows[part], "reference", row_offset=lo)
        rows = self._rows[part]
        canonical = first_copies(rows, self._keys[part]) if self._repeats else None
        unit = self._unit[part] if self.metric == "cosine" else None
        pair = prepare_pair(query, rows, self.metric, canonical=canonical, unit_reference=unit)
        return pair.similarity()[0]

    def rows(self, lo, hi):
        """The reference rows ``lo .. hi - 1`` as read (checked: NaN and inf refused)."""
        self._cover(lo, hi)
        rows = self._rows[lo - self._lo : hi - self._lo]
        if self._non_finite:
            check_finite(rows, "reference", row_offset=lo)
        return rows

    def _cover(self, lo, hi):
        if self._lo <= lo and hi <= self._hi:
            return
        # Read ahead as far again as asked, so that a window moving forward reads rarely; a
        # window stepping back onto the buffer (noisy positions, a track's window recentered)
        # reads as far behind, and keeps the rows it still holds instead of reading afresh.
        ahead = max(64, hi - lo)
        n_reference = self.n_reference
        back = self._lo < self._hi and lo < self._lo <= hi
        if back:
            new_lo, new_hi = max(0, lo - ahead), max(hi, min(self._hi, hi + ahead))
        elif self._lo <= lo <= self._hi and self._lo < self._hi:
            new_lo, new_hi = lo, min(n_reference, max(hi, self._hi) + ahead)  # forward
        else:
            new_lo, new_hi = lo, min(n_reference, hi + ahead)  # a jump: start afresh at lo
        keep_lo, keep_hi = max(new_lo, self._lo), min(new_hi, self._hi)
        if keep_lo >= keep_hi:
            keep_lo = keep_hi = new_lo
        size = new_hi - new_lo
        kept = slice(keep_lo - self._lo, keep_hi - self._lo)
        pieces = [(new_lo, keep_lo), (keep_hi, new_hi)]
        fresh = [read_rows(self.reference, a, b) if a < b else None for a, b in pieces]
        dtype = np.result_type(
            self._rows.dtype, *(rows.dtype for rows in fresh if rows is not None)
        )
        buffers = {
            "rows": np.empty((size, self._rows.shape[1]), dtype=dtype),
            "unit": np.empty(
                (size if self.metric == "cosine" else 0, self._rows.shape[1]), np.float32
            ),
            "keys": np.empty(size, dtype=self._keys.dtype),
        }
        middle = slice(keep_lo - new_lo, keep_hi - new_lo)
        buffers["rows"][middle] = self._rows[kept]
        buffers["keys"][middle] = self._keys[kept]
        if self.metric == "cosine":
            buffers["unit"][middle] = self._unit[kept]
        for (a, b), rows in zip(pieces, fresh):
            if rows is None:
                continue
            try:
                check_finite(rows, "reference", row_offset=a)
            except ValueError:
                self._non_finite = True
            blank = np.flatnonzero(degenerate_rows(rows))
            if blank.size:
                self.on_degenerate(a + int(blank[0]))
            part = slice(a - new_lo, b - new_lo)
            buffers["rows"][part] = rows
            if self.metric == "cosine":
                buffers["unit"][part] = unit_rows(rows)
            buffers["keys"][part] = sampled_keys(rows)
        self._rows, self._unit, self._keys = buffers["rows"], buffers["unit"], buffers["keys"]
        self._lo, self._hi = new_lo, new_hi
        # Whether two buffered rows may be copies (their sampled columns agree).
        self._repeats = len(np.unique(self._keys)) < size
