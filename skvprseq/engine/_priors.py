"""Position priors: the window of candidate reference frames of each query frame, from
frame indices (traverses recorded at known rates) or from noisy positions (GPS, odometry), and
the thinning of a traverse to one frame per distance travelled."""

import math

import numpy as np
from scipy.spatial import KDTree

from .._compat import StrOptions, validate_params
from .._constraints import POSITIVE_INT, POSITIVE_REAL
from .._validation import check_numeric_array
from ._ground_truth import check_positions

__all__ = ["aligned_windows", "resample_by_distance", "windows_from_positions"]


@validate_params(
    {
        "n_query": [POSITIVE_INT],
        "n_reference": [POSITIVE_INT, None],
        "size": [POSITIVE_INT],
        "ref_scale": [POSITIVE_REAL],
    },
    prefer_skip_nested_validation=True,
)
def aligned_windows(n_query, n_reference=None, *, size=75, ref_scale=1.0):
    """Center a window of ``size`` reference frames on each query's index-aligned frame.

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
    n_query, size, ref_scale = int(n_query), int(size), float(ref_scale)
    n_reference = n_query if n_reference is None else int(n_reference)
    if size > n_reference:
        raise ValueError(
            f"size={size} is larger than the reference traverse ({n_reference} frames)"
        )
    centre = np.minimum(np.floor(np.arange(n_query) * ref_scale).astype(np.int64), n_reference - 1)
    start = np.clip(centre - size // 2, 0, n_reference - size)
    return np.stack([start, start + size], axis=1)


# Distances within this relative difference are ties (the k-d tree and numpy may round the
# same distance differently in its last bits).
_TIE = 1e-12
# Frames per block of the reference path whose bounding boxes let a long run (a stationary
# stretch) or a tie among many equally near frames be followed without visiting every frame.
_BLOCK = 64
# Frames on each side of a point's nearest one that the first, vectorized pass of the runs
# looks at; queries per pass.
_RUN_SPAN = 32
_POINT_BLOCK = 4096


class _PathBlocks:
    """Bounding boxes of consecutive blocks of ``_BLOCK`` frames of a path."""

    def __init__(self, xy):
        self.xy = xy
        n_blocks = -(-len(xy) // _BLOCK)
        padded = np.concatenate([xy, np.repeat(xy[-1:], n_blocks * _BLOCK - len(xy), axis=0)])
        blocks = padded.reshape(n_blocks, _BLOCK, -1)
        self.low, self.high = blocks.min(axis=1), blocks.max(axis=1)

    def nearest_distance(self, point):
        """Distance from ``point`` to each block's box (0 inside it)."""
        gap = np.maximum(self.low - point, 0) + np.maximum(point - self.high, 0)
        return np.linalg.norm(gap, axis=1)

    def farthest_distance(self, point):
        """Distance from ``point`` to the farthest corner of each block's box."""
        return np.linalg.norm(
            np.maximum(np.abs(self.low - point), np.abs(self.high - point)), axis=1
        )

    def first_frame(self, point, blocks, test):
        """The first frame of the given blocks (in order) whose distance to ``point`` passes
        ``test``, or None."""
        for block in blocks:
            frames = np.arange(block * _BLOCK, min(len(self.xy), (block + 1) * _BLOCK))
            hit = test(np.linalg.norm(self.xy[frames] - point, axis=1))
            if hit.any():
                return int(frames[np.argmax(hit)])
        return None


def nearest_references(points, reference_xy, tree=None):
    """The nearest reference frame of each point, and its distance; of frames as near (a
    route passing a place twice, a parked robot), the first.

    A k-d tree (``scipy.spatial.KDTree``) finds the nearest two; where they tie, the blocks
    of the reference path are searched in order for the first frame as near.
    """
    tree = KDTree(reference_xy) if tree is None else tree
    if len(reference_xy) == 1:
        distance, nearest = tree.query(points)
        return np.zeros(len(points), dtype=np.int64), np.asarray(distance)
    distance, nearest = tree.query(points, k=2)
    nearest = np.asarray(nearest[:, 0], dtype=np.int64)
    tied = np.flatnonzero(distance[:, 1] <= distance[:, 0] * (1 + _TIE))
    if tied.size:
        path = _PathBlocks(reference_xy)
        for i in tied:
            bound = distance[i, 0] * (1 + _TIE)
            candidates = np.flatnonzero(path.nearest_distance(points[i]) <= bound)
            nearest[i] = path.first_frame(points[i], candidates, lambda d, b=bound: d <= b)
    return nearest, np.linalg.norm(reference_xy[nearest] - points, axis=1)


def _run_end(path, point, frame, radius, direction):
    """The first frame past ``frame`` going ``direction`` (+1 or -1) farther than ``radius``
    from ``point`` (-1 or ``n`` past the traverse's ends), skipping the blocks that lie
    wholly within the radius."""
    n_frames = len(path.xy)
    block = frame // _BLOCK
    # The rest of the frame's own block, then the blocks beyond it.
    own = np.arange(
        frame + direction, (block + (direction > 0)) * _BLOCK - (direction < 0), direction
    )
    own = own[(own >= 0) & (own < n_frames)]
    far = np.linalg.norm(path.xy[own] - point, axis=1) > radius
    if far.any():
        return int(own[np.argmax(far)])
    blocks = np.arange(block + direction, -1 if direction < 0 else len(path.low), direction)
    maybe = blocks[path.farthest_distance(point)[blocks] > radius]
    for candidate in maybe:
        frames = np.arange(candidate * _BLOCK, min(n_frames, (candidate + 1) * _BLOCK))[::direction]
        far = np.linalg.norm(path.xy[frames] - point, axis=1) > radius
        if far.any():
            return int(frames[np.argmax(far)])
    return -1 if direction < 0 else n_frames


def _runs_around_nearest(points, reference_xy, nearest, radius):
    """For each point, the run of consecutive reference frames within ``radius`` that holds
    its nearest one (within ``radius`` itself): ``(start, stop)``."""
    n_reference = len(reference_xy)
    windows = np.empty((len(points), 2), dtype=np.int64)
    offsets = np.arange(1, _RUN_SPAN + 1)
    path = None
    for first in range(0, len(points), _POINT_BLOCK):
        block = slice(first, first + _POINT_BLOCK)
        for side, direction in ((0, -1), (1, 1)):
            frames = nearest[block, None] + direction * offsets
            inside = (frames >= 0) & (frames < n_reference)
            gap = np.linalg.norm(
                reference_xy[np.clip(frames, 0, n_reference - 1)] - points[block, None], axis=-1
            )
            ends = ~inside | (gap > radius)
            found = ends.any(axis=1)
            end = nearest[block] + direction * (np.argmax(ends, axis=1) + 1)
            # Runs longer than the span: a stationary stretch, followed block by block.
            for i in np.flatnonzero(~found):
                path = _PathBlocks(reference_xy) if path is None else path
                end[i] = _run_end(path, points[first + i], int(frames[i, -1]), radius, direction)
            windows[block, side] = end + 1 if direction < 0 else end
    return windows


@validate_params(
    {
        "query_xy": ["array-like"],
        "reference_xy": ["array-like"],
        "radius": [POSITIVE_REAL],
        "outside": [StrOptions({"raise", "nearest"})],
    },
    prefer_skip_nested_validation=True,
)
def windows_from_positions(query_xy, reference_xy, *, radius, outside="raise"):
    """Prior windows from noisy positions: the reference frames within ``radius`` of each query.

    A query's window is the run of *consecutive* reference frames within ``radius`` of its
    position that holds its nearest reference frame (a route that passes the same place twice
    gives two runs; the window is the nearer one; of frames exactly as near, the first). The
    nearest frames come from a k-d tree (``scipy.spatial.KDTree``), the runs from the frames
    around them, never from all ``n_query x n_reference`` distances, so a stationary stretch
    (a parked robot) costs its length, not its square.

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
    radius = float(radius)
    nearest, distance = nearest_references(query_xy, reference_xy)
    lost = np.flatnonzero(distance > radius)
    if lost.size and outside == "raise":
        frame = int(lost[0])
        raise ValueError(
            f"no reference frame lies within radius={radius:g} of query frame {frame} (the "
            f"nearest is {distance[frame]:.3g} away; {lost.size} query frames have none); pass "
            "a larger radius, or outside='nearest' to give such frames the window of their "
            "nearest reference frame"
        )
    # A query with none within the radius stands, for its window, at its nearest frame.
    points = query_xy.copy()
    points[lost] = reference_xy[nearest[lost]]
    return _runs_around_nearest(points, reference_xy, nearest, radius)


@validate_params(
    {"positions": ["array-like"], "spacing": [POSITIVE_REAL]},
    prefer_skip_nested_validation=True,
)
def resample_by_distance(positions, spacing):
    """The frames kept when a traverse is thinned to one frame per ``spacing`` of path length.

    The first frame is kept, then each frame at least ``spacing`` along the path (the summed
    distances between consecutive positions) from the last frame kept: the paper's sampling
    of its traverses at 1 m, which makes two traverses driven at different speeds
    frame-aligned up to the spacing.

    Parameters
    ----------
    positions : array-like of shape (n_frames, n_dims)
        The traverse's positions, in frame order (e.g. UTM metres).
    spacing : float
        Path length between kept frames, in the positions' unit.

    Returns
    -------
    kept : ndarray of int64, shape (n_kept,)
        Increasing frame indices, starting with 0.

    Raises
    ------
    ValueError
        When ``spacing`` is below the float64 resolution of the path's length (such as
        ``1e-12`` on a path 20,000 units long): distances that close cannot be told apart.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import resample_by_distance
    >>> x = np.array([0.0, 0.4, 0.9, 1.0, 1.2, 2.5, 2.6, 4.0])  # a robot slowing and speeding
    >>> resample_by_distance(np.c_[x, np.zeros(8)], spacing=1.0).tolist()
    [0, 3, 5, 7]
    """
    positions = check_numeric_array(positions, "positions", ndim=2, dtype=np.float64)
    if positions.shape[0] == 0 or positions.shape[1] == 0:
        raise ValueError(
            f"positions must hold at least one position of at least one coordinate, got shape "
            f"{positions.shape}"
        )
    spacing = float(spacing)
    # Distances square the coordinates, and differences of coordinates near the largest
    # float overflow: positions and spacing are scaled by one power of two (exactly, so the
    # frames kept do not change) to a largest coordinate about 1.
    exponent = -math.frexp(np.abs(positions).max())[1]
    positions = np.ldexp(positions, exponent)
    with np.errstate(over="ignore"):  # a spacing beyond the largest float keeps frame 0 only
        spacing = float(np.ldexp(spacing, exponent))
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))])
    # Past the point where floats are further apart than the spacing, the next frame kept
    # would be the last one again: refused, as the search below would never end.
    resolution = float(np.spacing(along[-1]))
    if spacing < resolution:
        raise ValueError(
            f"spacing={math.ldexp(spacing, -exponent):g} is below the resolution of the path "
            f"length: along the {len(along):,} frames, {math.ldexp(along[-1], -exponent):g} "
            f"long, float64 tells apart distances only "
            f"{math.ldexp(resolution, -exponent):.3g} apart; pass a larger spacing"
        )
    kept = [0]
    # Each next frame kept is the first at least `spacing` further along: a binary search.
    while True:
        following = int(np.searchsorted(along, along[kept[-1]] + spacing, side="left"))
        if following >= len(along):
            return np.array(kept, dtype=np.int64)
        kept.append(following)
