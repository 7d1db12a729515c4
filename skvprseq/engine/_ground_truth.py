"""Ground truth: which reference frames are correct matches for each query, as a sparse matrix."""

import numbers

import numpy as np
import scipy.sparse as sp
from scipy.spatial import KDTree

from .._validation import check_int, check_numeric_array, check_real


def _csr(rows, cols, n_query, n_reference):
    matrix = sp.csr_array(
        (np.ones(len(rows), dtype=bool), (rows, cols)), shape=(n_query, n_reference)
    )
    matrix.sum_duplicates()
    return matrix


def _check_indices(values, name, bound):
    values = np.asarray(values)
    if values.size == 0:
        return values.astype(np.int64)
    if values.dtype.kind not in "iu":
        integral = values.dtype.kind == "f" and np.all(values == np.round(values))
        if not integral:
            raise TypeError(f"{name} must be integer frame indices, got dtype {values.dtype}")
    values = values.astype(np.int64)
    if values.min() < 0 or values.max() >= bound:
        raise ValueError(
            f"{name} must lie in [0, {bound}), got indices from {values.min()} to {values.max()}"
        )
    return values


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


def _from_lists(gt, n_query, n_reference):
    if len(gt) != n_query:
        raise ValueError(
            f"ground_truth lists one entry per query: expected {n_query}, got {len(gt)}"
        )
    rows, cols = [], []
    for query, refs in enumerate(gt):
        if isinstance(refs, numbers.Integral):
            refs = [refs]
        refs = np.asarray(list(refs)).ravel()
        rows.append(np.full(refs.size, query, dtype=np.int64))
        cols.append(refs)
    cols = _check_indices(np.concatenate(cols), "ground_truth reference indices", n_reference)
    return _csr(np.concatenate(rows), cols, n_query, n_reference)


def _from_object_rows(gt, n_query, n_reference):
    queries = _check_indices(
        np.array([np.asarray(q).item() for q in gt[:, 0]]), "ground_truth query indices", n_query
    )
    lists = [[] for _ in range(n_query)]
    for query, refs in zip(queries, gt[:, 1]):
        refs = [refs] if isinstance(refs, numbers.Integral) else list(np.ravel(refs))
        lists[query].extend(refs)
    return _from_lists(lists, n_query, n_reference)


def as_ground_truth(gt, n_query, n_reference):
    """Convert any common ground-truth form to a boolean sparse matrix.

    Parameters
    ----------
    gt : sparse matrix, ndarray or sequence
        One of: a sparse or dense boolean matrix of shape ``(n_query, n_reference)``; a
        sequence of ``n_query`` iterables of reference indices; the ``(n_rows, 2)`` object
        array ``[query, list_of_references]`` of VPR-Bench and the paper's notebooks; an
        integer array of ``(query, reference)`` pairs of shape ``(n_pairs, 2)``.
    n_query, n_reference : int
        Traverse lengths.

    Returns
    -------
    ground_truth : scipy.sparse.csr_array of bool, shape (n_query, n_reference)
        ``ground_truth[i, j]`` is True where reference ``j`` is a correct match for query ``i``.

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
    """
    n_query = check_int(n_query, "n_query", minimum=1)
    n_reference = check_int(n_reference, "n_reference", minimum=1)
    if sp.issparse(gt):
        return _from_matrix(gt, n_query, n_reference)
    if isinstance(gt, (str, bytes)) or not hasattr(gt, "__len__"):
        raise TypeError(
            f"ground_truth must be a matrix, a sequence of per-query reference lists or an "
            f"array of (query, reference) pairs, got {type(gt).__name__}"
        )
    if isinstance(gt, np.ndarray) and gt.dtype == object and gt.ndim == 2 and gt.shape[1] == 2:
        return _from_object_rows(gt, n_query, n_reference)
    if isinstance(gt, np.ndarray) and gt.dtype != object:
        if gt.dtype == bool:
            if gt.ndim != 2:
                raise ValueError(f"a boolean ground_truth must be 2-D, got shape {gt.shape}")
            return _from_matrix(gt, n_query, n_reference)
        if gt.ndim == 2 and gt.shape[1] == 2:
            queries = _check_indices(gt[:, 0], "ground_truth query indices", n_query)
            refs = _check_indices(gt[:, 1], "ground_truth reference indices", n_reference)
            return _csr(queries, refs, n_query, n_reference)
        raise ValueError(
            "a numeric ground_truth array must be (query, reference) pairs of shape "
            f"(n_pairs, 2); a matrix must have dtype bool. Got dtype {gt.dtype}, shape {gt.shape}"
        )
    return _from_lists(gt, n_query, n_reference)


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
    n_query = check_int(n_query, "n_query", minimum=1)
    n_reference = (
        n_query if n_reference is None else check_int(n_reference, "n_reference", minimum=1)
    )
    tolerance = check_int(tolerance, "tolerance", minimum=0)
    offsets = np.arange(-tolerance, tolerance + 1)
    rows = np.repeat(np.arange(n_query), offsets.size)
    cols = rows + np.tile(offsets, n_query)
    keep = (cols >= 0) & (cols < n_reference)
    return _csr(rows[keep], cols[keep], n_query, n_reference)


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
    query_xy = check_numeric_array(query_xy, "query_xy", ndim=2, dtype=np.float64)
    reference_xy = check_numeric_array(reference_xy, "reference_xy", ndim=2, dtype=np.float64)
    if query_xy.shape[1] != reference_xy.shape[1]:
        raise ValueError(
            f"query_xy and reference_xy must have the same number of coordinates, got "
            f"{query_xy.shape[1]} and {reference_xy.shape[1]}"
        )
    radius = check_real(radius, "radius", low=0.0, low_open=True)
    # Two k-d trees find the pairs within the radius in O(n log n + pairs), never looking at
    # all n_query * n_reference distances.
    pairs = KDTree(query_xy).sparse_distance_matrix(
        KDTree(reference_xy), radius, output_type="ndarray"
    )
    return _csr(pairs["i"], pairs["j"], len(query_xy), len(reference_xy))
