"""Position priors: the window of candidate reference frames of each query frame, from
frame indices (traverses recorded at known rates) or from noisy positions (GPS, odometry)."""

import numpy as np
from scipy.spatial import KDTree

from .._validation import check_int, check_real
from ._ground_truth import check_positions

__all__ = ["aligned_windows", "windows_from_positions"]


def aligned_windows(n_query, n_reference=None, *, size=75, ref_scale=1.0):
    """Windows of ``size`` reference frames centred on each query's index-aligned frame.

    For traverses recorded along the same route at known rates: query ``i`` was taken near
    reference ``c = floor(i * ref_scale)``, and its window is ``[c - size // 2, c - size // 2 +
    size)``, shifted to stay inside the reference traverse near its ends (so every window
    holds ``size`` frames).

    Parameters
    ----------
    n_query : int
        Frames of the query traverse.
    n_reference : int, optional
        Frames of the reference traverse; by default ``n_query``.
    size : int, default=75
        Reference frames per window, at most ``n_reference``.
    ref_scale : float, default=1.0
        Reference frames per query frame.

    Returns
    -------
    windows : ndarray of int64, shape (n_query, 2)
        ``(start, stop)`` of each query's window, half-open.

    Examples
    --------
    >>> from skvprseq import aligned_windows
    >>> aligned_windows(6, size=3).tolist()
    [[0, 3], [0, 3], [1, 4], [2, 5], [3, 6], [3, 6]]
    """
    n_query = check_int(n_query, "n_query", minimum=1)
    n_reference = (
        n_query if n_reference is None else check_int(n_reference, "n_reference", minimum=1)
    )
    size = check_int(size, "size", minimum=1)
    ref_scale = check_real(ref_scale, "ref_scale", low=0.0, low_open=True)
    if size > n_reference:
        raise ValueError(
            f"size={size} is larger than the reference traverse ({n_reference} frames)"
        )
    centre = np.minimum(np.floor(np.arange(n_query) * ref_scale).astype(np.int64), n_reference - 1)
    start = np.clip(centre - size // 2, 0, n_reference - size)
    return np.stack([start, start + size], axis=1)


def _runs_around_nearest(points, reference_xy, tree, radius):
    """For each point, the run of consecutive reference frames within ``radius`` that holds
    its nearest one: ``(start, stop)``, or ``(-1, -1)`` where none is within the radius."""
    pairs = KDTree(points).sparse_distance_matrix(tree, radius, output_type="ndarray")
    windows = np.full((len(points), 2), -1, dtype=np.int64)
    if len(pairs) == 0:
        return windows
    order = np.lexsort((pairs["j"], pairs["i"]))
    point, frame, distance = pairs["i"][order], pairs["j"][order], pairs["v"][order]
    # A run breaks where the point changes or the frames are not consecutive.
    breaks = np.ones(len(point), dtype=bool)
    breaks[1:] = (point[1:] != point[:-1]) | (frame[1:] != frame[:-1] + 1)
    run = np.cumsum(breaks) - 1
    run_first = np.flatnonzero(breaks)
    run_last = np.append(run_first[1:], len(point)) - 1
    # The nearest frame of each point: the smallest distance, ties to the smallest index.
    nearest = np.lexsort((frame, distance, point))
    first_of_point = np.ones(len(nearest), dtype=bool)
    first_of_point[1:] = point[nearest][1:] != point[nearest][:-1]
    nearest = nearest[first_of_point]
    runs = run[nearest]
    windows[point[nearest]] = np.stack([frame[run_first[runs]], frame[run_last[runs]] + 1], axis=1)
    return windows


def windows_from_positions(query_xy, reference_xy, *, radius, outside="raise"):
    """Prior windows from noisy positions: the reference frames within ``radius`` of each query.

    A query's window is the run of *consecutive* reference frames within ``radius`` of its
    position that holds its nearest reference frame (a route that passes the same place twice
    gives two runs; the window is the nearer one). Neighbours come from k-d trees
    (``scipy.spatial.KDTree``), never from all ``n_query x n_reference`` distances.

    Parameters
    ----------
    query_xy : array-like of shape (n_query, n_dims)
        Query positions, e.g. GPS in UTM metres (noisy: the radius should cover the noise).
    reference_xy : array-like of shape (n_reference, n_dims)
        Reference positions, in the same frame and unit.
    radius : float
        Largest distance at which a reference frame is still a candidate.
    outside : {"raise", "nearest"}, default="raise"
        What to do for a query with no reference frame within ``radius``: raise a
        ValueError naming the first such query, or give it the window of its nearest
        reference frame (the run within ``radius`` of that frame's own position), as if the
        query stood there.

    Returns
    -------
    windows : ndarray of int64, shape (n_query, 2)
        ``(start, stop)`` of each query's window, half-open, never empty.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import windows_from_positions
    >>> reference_xy = np.c_[np.arange(10.0), np.zeros(10)]  # a frame per metre
    >>> query_xy = np.array([[2.2, 0.5], [7.9, -0.3]])
    >>> windows_from_positions(query_xy, reference_xy, radius=2.0).tolist()
    [[1, 5], [6, 10]]
    """
    query_xy, reference_xy = check_positions(query_xy, reference_xy)
    radius = check_real(radius, "radius", low=0.0, low_open=True)
    if outside not in ("raise", "nearest"):
        raise ValueError(f"outside must be 'raise' or 'nearest', got {outside!r}")
    tree = KDTree(reference_xy)
    windows = _runs_around_nearest(query_xy, reference_xy, tree, radius)
    lost = np.flatnonzero(windows[:, 0] < 0)
    if lost.size and outside == "raise":
        frame = int(lost[0])
        distance, _ = tree.query(query_xy[frame])
        raise ValueError(
            f"no reference frame lies within radius={radius:g} of query frame {frame} (the "
            f"nearest is {distance:.3g} away; {lost.size} query frames have none); pass a "
            "larger radius, or outside='nearest' to give such frames the window of their "
            "nearest reference frame"
        )
    if lost.size:
        _, nearest = tree.query(query_xy[lost])
        windows[lost] = _runs_around_nearest(reference_xy[nearest], reference_xy, tree, radius)
    return windows
