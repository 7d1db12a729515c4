"""Ground truth: which reference frames are correct matches for each query, as a sparse matrix."""

import math
import numbers
import warnings
from collections.abc import Mapping, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.spatial import KDTree

from .._compat import validate_params
from .._constraints import NON_NEGATIVE_INT, POSITIVE_INT, POSITIVE_REAL
from .._validation import check_numeric_array


def _csr(rows, cols, n_query, n_reference):
    matrix = sp.csr_array(
        (np.ones(len(rows), dtype=bool), (rows, cols)), shape=(n_query, n_reference)
    )
    matrix.sum_duplicates()
    return matrix


def _check_indices(values, name, bound):
    values = np.asarray(values)
    if values.size == 0:
        return np.zeros(0, dtype=np.int64)
    if values.dtype.kind not in "iu":
        integral = (
            values.dtype.kind == "f"
            and np.isfinite(values).all()
            and np.all(values == np.round(values))
        )
        if not integral:
            raise TypeError(f"{name} must be integer frame indices, got dtype {values.dtype}")
    if values.min() < 0 or values.max() >= bound:
        raise ValueError(
            f"{name} must lie in [0, {bound}), got indices from {values.min()} to {values.max()}"
        )
    return values.astype(np.int64)


def _from_matrix(gt, n_query, n_reference):
    if gt.shape != (n_query, n_reference):
        raise ValueError(
            f"ground_truth must have shape (n_query, n_reference) = ({n_query}, {n_reference}), "
            f"got {gt.shape}"
        )
    if sp.issparse(gt):
        matrix = sp.csr_array(gt, copy=True)
        if matrix.dtype.kind == "f" and not np.all(np.isfinite(matrix.data)):
            raise ValueError("ground_truth must not hold NaN or inf")
        matrix = matrix.astype(bool)
    else:
        matrix = sp.csr_array(gt)
    matrix.eliminate_zeros()
    matrix.sort_indices()
    return matrix


# Wording shared by the errors that tell a caller how to say which form they mean.
_EXPLICIT_FORMS = (
    "say which form you mean: (query, reference) pairs as an integer array of shape "
    "(n_pairs, 2) (np.asarray(ground_truth)), a boolean matrix (np.asarray(ground_truth, "
    "dtype=bool)), or per-query lists as sets ([set(refs) for refs in ground_truth])"
)


def _reference_list(refs, query):
    """The reference indices of one query's entry, as a 1-D array (not yet range-checked)."""
    where = f"ground_truth entry {query} (the references of query {query})"
    if refs is None:
        raise TypeError(
            f"{where} is None; give an empty list for a query without a correct reference"
        )
    if isinstance(refs, (bool, np.bool_)):
        raise TypeError(
            f"{where} is the boolean {refs!r}, not a reference index; for a boolean matrix "
            "pass np.asarray(ground_truth, dtype=bool)"
        )
    if isinstance(refs, numbers.Number):
        return np.asarray([refs])
    if isinstance(refs, (str, bytes)) or not hasattr(refs, "__iter__"):
        raise TypeError(
            f"{where} must be an integer or an iterable of reference indices, got "
            f"{type(refs).__name__}"
        )
    if isinstance(refs, np.ndarray) and refs.dtype != object:
        values = refs.ravel()
    else:
        items = list(refs)
        for item in items:
            if isinstance(item, (bool, np.bool_)):
                raise TypeError(
                    f"{where} holds the boolean {item!r}, not a reference index; for a boolean "
                    "matrix pass np.asarray(ground_truth, dtype=bool)"
                )
            if np.ndim(item) != 0 or isinstance(item, (str, bytes)):
                raise ValueError(
                    f"{where} must be a flat list of reference indices, got an item {item!r}"
                )
        values = np.asarray(items)
    if values.dtype == bool:
        raise TypeError(
            f"{where} holds booleans, not reference indices; for a boolean matrix pass "
            "np.asarray(ground_truth, dtype=bool)"
        )
    return values


def _check_unambiguous(gt, entries, n_reference):
    """Reject a list that reads as per-query lists but also as pairs or as a 0/1 matrix.

    Only Python sequences whose entries are all ordered (lists, tuples, arrays) of one
    common length ``k`` can be mistaken: for ``k == 2`` as ``(query, reference)`` pairs, for
    ``k == n_reference`` with every value 0 or 1 as the rows of a 0/1 matrix.
    """
    if not all(isinstance(refs, (list, tuple, np.ndarray)) for refs in gt):
        return
    widths = {values.size for values in entries}
    if len(widths) != 1:
        return
    width = widths.pop()
    if width == 2:
        other = "(query, reference) pairs"
    elif width == n_reference and all(np.isin(values, (0, 1)).all() for values in entries):
        other = "the 0/1 rows of a matrix"
    else:
        return
    raise ValueError(
        f"ground_truth is ambiguous: a list of {len(gt)} lists of {width} numbers each reads "
        f"as per-query reference lists but also as {other}; {_EXPLICIT_FORMS}"
    )


def _from_lists(gt, n_query, n_reference, *, explicit=False):
    if len(gt) != n_query:
        raise ValueError(
            f"ground_truth lists one entry per query: expected {n_query}, got {len(gt)} (a "
            "list is read as per-query reference lists; pass (query, reference) pairs as an "
            "integer array of shape (n_pairs, 2))"
        )
    entries = [_reference_list(refs, query) for query, refs in enumerate(gt)]
    if not explicit:
        _check_unambiguous(gt, entries, n_reference)
    rows = [np.full(values.size, query, dtype=np.int64) for query, values in enumerate(entries)]
    cols = _check_indices(np.concatenate(entries), "ground_truth reference indices", n_reference)
    return _csr(np.concatenate(rows), cols, n_query, n_reference)


def _from_object_rows(gt, n_query, n_reference):
    queries = []
    for row, query in enumerate(gt[:, 0]):
        if np.ndim(query) != 0 or query is None or isinstance(query, (bool, np.bool_, str)):
            raise TypeError(f"ground_truth row {row} must start with a query index, got {query!r}")
        queries.append(query)
    queries = _check_indices(np.asarray(queries), "ground_truth query indices", n_query)
    lists = [[] for _ in range(n_query)]
    for query, refs in zip(queries, gt[:, 1]):
        lists[query].extend(_reference_list(refs, query).tolist())
    return _from_lists(lists, n_query, n_reference, explicit=True)


def _check_sequence(gt):
    """``gt`` if it is a sequence of per-query entries (a list, a tuple): other objects with a
    length iterate over something else (a dict over its keys, a DataFrame over its column
    labels), which would be read as per-query lists without a word."""
    if isinstance(gt, Mapping):
        raise TypeError(
            f"ground_truth is a {type(gt).__name__}, whose iteration gives its keys, not "
            "per-query reference lists: for a {query: references} mapping pass "
            "[mapping.get(query, []) for query in range(n_query)]"
        )
    if hasattr(gt, "columns"):
        raise TypeError(
            f"ground_truth is a {type(gt).__name__}, whose iteration gives its column labels: "
            "for a table of (query, reference) pairs pass "
            'frame[["query", "reference"]].to_numpy()'
        )
    if isinstance(gt, (str, bytes)) or not isinstance(gt, Sequence):
        raise TypeError(
            f"ground_truth must be a matrix, a sequence of per-query reference lists or an "
            f"array of (query, reference) pairs, got {type(gt).__name__}"
        )
    return gt


def _warn_uncovered(matrix):
    n_query = matrix.shape[0]
    covered = int(np.count_nonzero(np.diff(matrix.indptr)))
    if 2 * covered < n_query:
        warnings.warn(
            f"ground_truth names a correct reference for only {covered} of {n_query} queries: "
            "most queries have none, and count as misses in every chunk. Check that the "
            "indices are 0-based and cover the query traverse.",
            UserWarning,
            stacklevel=4,  # past as_ground_truth and its validate_params wrapper
        )


@validate_params(
    {
        "gt": ["array-like", "sparse matrix"],
        "n_query": [POSITIVE_INT],
        "n_reference": [POSITIVE_INT],
    },
    prefer_skip_nested_validation=True,
)
def as_ground_truth(gt, n_query, n_reference):
    """Convert any common ground-truth form to a boolean sparse matrix.

    The form is decided by the type of ``gt``, never guessed from its values:

    - a scipy sparse matrix, or a numpy array of dtype bool: the matrix itself, of shape
      ``(n_query, n_reference)``;
    - a numpy array of numbers: ``(query, reference)`` pairs, shape ``(n_pairs, 2)`` (a
      numeric matrix is refused: a matrix must have dtype bool);
    - the ``(n_rows, 2)`` object array ``[query, list_of_references]`` of VPR-Bench and the
      paper's notebooks (rows keyed by their query index, which may repeat);
    - a 1-D object array, or a Python list or tuple, of ``n_query`` per-query entries: each
      an integer, or a flat iterable (list, tuple, set, range, 1-D array) of reference indices,
      possibly empty; the entries may differ in length (ragged).

    Other objects are refused, whatever they hold: a dict iterates over its keys and a pandas
    DataFrame over its column labels, which would read as per-query lists.

    A Python list of lists is ambiguous when it would read as another form too, and is then
    refused with a ValueError that names the explicit forms: when every entry is a list,
    tuple or array of the same length ``k`` and either ``k == 2`` (it also reads as
    ``(query, reference)`` pairs) or ``k == n_reference`` with every value 0 or 1 (it also
    reads as the rows of a 0/1 matrix, as ``np.eye(4, dtype=int).tolist()`` does). Give such
    per-query lists as sets, or as a 1-D object array, instead. Booleans are never reference
    indices (``[[True], ...]`` is refused), and an entry ``None`` is refused (an empty list
    says "no correct reference").

    Parameters
    ----------
    gt : sparse matrix, ndarray or sequence
        One of the forms above.
    n_query, n_reference : int
        Traverse lengths.

    Returns
    -------
    ground_truth : scipy.sparse.csr_array of bool, shape (n_query, n_reference)
        ``ground_truth[i, j]`` is True where reference ``j`` is a correct match for query ``i``.

    Warns
    -----
    UserWarning
        When fewer than half of the queries have a correct reference: the others count as
        misses in every chunk, which usually means the indices are off (1-based, or a
        subset of the traverse).

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import as_ground_truth
    >>> pairs = np.array([[0, 0], [0, 1], [1, 1], [2, 2]])
    >>> as_ground_truth(pairs, 3, 3).toarray().astype(int)
    array([[1, 1, 0],
           [0, 1, 0],
           [0, 0, 1]])
    >>> as_ground_truth([[0, 1], [1], [2, 1]], 3, 3).nnz
    5
    >>> as_ground_truth([{0, 1}, {1, 2}, {2, 0}], 3, 3).nnz  # sets: never pairs nor rows
    6
    """
    matrix = _convert(gt, int(n_query), int(n_reference))
    _warn_uncovered(matrix)
    return matrix


def _convert(gt, n_query, n_reference):
    if sp.issparse(gt):
        return _from_matrix(gt, n_query, n_reference)
    if not isinstance(gt, np.ndarray):
        return _from_lists(_check_sequence(gt), n_query, n_reference)
    if gt.dtype == object:
        if gt.ndim == 1:
            return _from_lists(gt, n_query, n_reference, explicit=True)
        if gt.ndim == 2 and gt.shape[1] == 2:
            return _from_object_rows(gt, n_query, n_reference)
        raise ValueError(
            "an object ground_truth array must be per-query reference lists (1-D) or "
            f"[query, list_of_references] rows of shape (n_rows, 2), got shape {gt.shape}"
        )
    if gt.dtype == bool:
        if gt.ndim != 2:
            raise ValueError(f"a boolean ground_truth must be 2-D, got shape {gt.shape}")
        return _from_matrix(gt, n_query, n_reference)
    if gt.dtype.kind not in "iuf":
        raise TypeError(
            f"ground_truth must hold integer indices or booleans, got an array of dtype {gt.dtype}"
        )
    if gt.ndim == 2 and gt.shape[1] == 2:
        queries = _check_indices(gt[:, 0], "ground_truth query indices", n_query)
        refs = _check_indices(gt[:, 1], "ground_truth reference indices", n_reference)
        return _csr(queries, refs, n_query, n_reference)
    raise ValueError(
        "a numeric ground_truth array must be (query, reference) pairs of shape "
        f"(n_pairs, 2); a matrix must have dtype bool. Got dtype {gt.dtype}, shape {gt.shape}"
    )


@validate_params(
    {
        "n_query": [POSITIVE_INT],
        "n_reference": [POSITIVE_INT, None],
        "tolerance": [NON_NEGATIVE_INT],
    },
    prefer_skip_nested_validation=True,
)
def ground_truth_from_tolerance(n_query, n_reference=None, *, tolerance=2):
    """Ground truth for index-aligned traverses: query ``i`` matches ``|i - j| <= tolerance``.

    Parameters
    ----------
    n_query : int
        Number of query frames.
    n_reference : int, optional
        Number of reference frames; defaults to ``n_query``.
    tolerance : int, default=2
        Frames either side of the aligned reference that still count as correct.

    Returns
    -------
    ground_truth : scipy.sparse.csr_array of bool, shape (n_query, n_reference)

    Examples
    --------
    >>> from skvprseq import ground_truth_from_tolerance
    >>> ground_truth_from_tolerance(4, tolerance=1).toarray().astype(int)
    array([[1, 1, 0, 0],
           [1, 1, 1, 0],
           [0, 1, 1, 1],
           [0, 0, 1, 1]])
    """
    # Python ints: numpy's would overflow in the products below.
    n_query, tolerance = int(n_query), int(tolerance)
    n_reference = n_query if n_reference is None else int(n_reference)
    if tolerance >= max(n_query, n_reference) and n_query * n_reference > 1:
        warnings.warn(
            f"tolerance={tolerance} reaches past both traverses ({n_query} query and "
            f"{n_reference} reference frames): every reference is a correct match for every "
            "query",
            UserWarning,
            stacklevel=3,  # past the validate_params wrapper, to the caller
        )
    # Row i holds the columns [max(0, i - tolerance), min(n_reference, i + tolerance + 1)):
    # built from the row bounds, the work is the number of matches, whatever the tolerance.
    rows = np.arange(n_query, dtype=np.int64)
    first = np.clip(rows - tolerance, 0, n_reference)
    counts = np.clip(rows + tolerance + 1, 0, n_reference) - first
    counts = np.maximum(counts, 0)
    indptr = np.concatenate([[0], np.cumsum(counts)])
    indices = np.arange(indptr[-1], dtype=np.int64) - np.repeat(indptr[:-1] - first, counts)
    return sp.csr_array(
        (np.ones(indptr[-1], dtype=bool), indices, indptr), shape=(n_query, n_reference)
    )


def check_positions(query_xy, reference_xy):
    """Query and reference positions as finite float64 ``(n, n_dims)`` arrays of one ``n_dims``,
    each with at least one position."""
    query_xy = check_numeric_array(query_xy, "query_xy", ndim=2, dtype=np.float64)
    reference_xy = check_numeric_array(reference_xy, "reference_xy", ndim=2, dtype=np.float64)
    if query_xy.shape[1] != reference_xy.shape[1]:
        raise ValueError(
            f"query_xy and reference_xy must have the same number of coordinates, got "
            f"{query_xy.shape[1]} and {reference_xy.shape[1]}"
        )
    for name, positions in (("query_xy", query_xy), ("reference_xy", reference_xy)):
        if positions.shape[0] == 0 or positions.shape[1] == 0:
            raise ValueError(
                f"{name} must hold at least one position of at least one coordinate, got "
                f"shape {positions.shape}"
            )
    return query_xy, reference_xy


# What a radius that makes every pair correct does (a warning the command line refuses on).
EVERY_PAIR_WITHIN = "reaches every reference position from every query position"


@validate_params(
    {"query_xy": ["array-like"], "reference_xy": ["array-like"], "radius": [POSITIVE_REAL]},
    prefer_skip_nested_validation=True,
)
def ground_truth_from_positions(query_xy, reference_xy, *, radius):
    """Ground truth from metric positions: references within ``radius`` of each query.

    Parameters
    ----------
    query_xy : array-like of shape (n_query, n_dims)
        Query positions, in metres (e.g. UTM easting, northing).
    reference_xy : array-like of shape (n_reference, n_dims)
        Reference positions, in the same frame.
    radius : float
        Largest distance, in the positions' unit, at which a reference still counts as correct.

    Returns
    -------
    ground_truth : scipy.sparse.csr_array of bool, shape (n_query, n_reference)

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import ground_truth_from_positions
    >>> xy = np.c_[np.arange(4.0), np.zeros(4)]
    >>> ground_truth_from_positions(xy, xy, radius=1.0).sum(axis=1).tolist()
    [2, 3, 3, 2]
    """
    query_xy, reference_xy = check_positions(query_xy, reference_xy)
    radius = float(radius)
    # Distances square the coordinates: scaled by a power of two (exactly, and the same for
    # every distance) so that the largest coordinate or the radius is about 1, positions
    # around 1e300 do not overflow nor positions around 1e-300 underflow.
    largest = max(np.abs(query_xy).max(), np.abs(reference_xy).max(), radius)
    exponent = -math.frexp(largest)[1]
    query_xy, reference_xy = np.ldexp(query_xy, exponent), np.ldexp(reference_xy, exponent)
    # Two k-d trees find the pairs within the radius in O(n log n + pairs), never looking at
    # all n_query * n_reference distances.
    pairs = KDTree(query_xy).sparse_distance_matrix(
        KDTree(reference_xy), math.ldexp(radius, exponent), output_type="ndarray"
    )
    n_query, n_reference = len(query_xy), len(reference_xy)
    if len(pairs) == n_query * n_reference > 1:
        warnings.warn(
            f"radius={radius:g} {EVERY_PAIR_WITHIN} ({n_query} query and {n_reference} "
            "reference frames): every reference is a correct match for every query",
            UserWarning,
            stacklevel=3,  # past the validate_params wrapper, to the caller
        )
    return _csr(pairs["i"], pairs["j"], n_query, n_reference)
