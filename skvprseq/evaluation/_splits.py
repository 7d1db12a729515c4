"""Splits that respect the order of the chunks: the paper's contiguous split, blocked K-fold."""

import math
from numbers import Integral, Real

import numpy as np
from sklearn.model_selection import BaseCrossValidator

from .._compat import validate_parameter_constraints, validate_params
from .._constraints import NON_NEGATIVE_INT, StrictInterval
from .._validation import check_value, n_samples
from ..engine._chunks import Chunks

# The share of the chunks in one part of a split, which may be none or all of them.
_PART = StrictInterval(Real, 0, 1, closed="both")
# The authors' split of the chunk list, in route order: 30 % train, 20 % validation, 50 % test.
PAPER_FRACTIONS = (0.3, 0.2, 0.5)
# Fractions such as 0.3 * 1170 land a hair below an integer in floating point
# (350.99999999999994); the split must still give the paper's 351.
_FLOOR_TOLERANCE = 1e-9


@validate_params(
    {"n_chunks": [StrictInterval(Integral, 3, None, closed="left")], "fractions": ["array-like"]},
    prefer_skip_nested_validation=True,
)
def paper_split(n_chunks, fractions=PAPER_FRACTIONS):
    """Cut ``n_chunks`` ordered chunks into contiguous train, validation and test parts.

    The authors' rule: ``n_train = int(f_train * n)``, ``n_valid = int((f_train + f_valid) *
    n) - n_train`` and the rest is the test part, in route order. It reproduces the chunk
    counts of the paper's Table I (765 chunks -> 229 / 153 / 383).

    Parameters
    ----------
    n_chunks : int
        Number of chunks, at least 3.
    fractions : tuple of 3 float, default=(0.3, 0.2, 0.5)
        Train, validation and test fractions, non-negative and summing to 1.

    Returns
    -------
    train, valid, test : ndarray of int64
        Consecutive chunk indices; together they are ``0, 1, ..., n_chunks - 1``.

    Examples
    --------
    >>> from skvprseq import paper_split
    >>> train, valid, test = paper_split(765)
    >>> len(train), len(valid), len(test)
    (229, 153, 383)
    >>> int(valid[0]), int(test[0])
    (229, 382)
    """
    fractions = check_fractions(fractions)
    n_train = math.floor(fractions[0] * n_chunks + _FLOOR_TOLERANCE)
    n_first_two = math.floor((fractions[0] + fractions[1]) * n_chunks + _FLOOR_TOLERANCE)
    indices = np.arange(n_chunks, dtype=np.int64)
    return indices[:n_train], indices[n_train:n_first_two], indices[n_first_two:]


def check_fractions(fractions):
    """``fractions`` of :func:`paper_split` as 3 floats in [0, 1] summing to 1."""
    if len(fractions) != 3:
        raise ValueError(f"fractions must hold 3 numbers (train, valid, test), got {fractions!r}")
    fractions = [check_value(f, _PART, "each of fractions") for f in fractions]
    if not math.isclose(sum(fractions), 1.0, abs_tol=1e-9):
        raise ValueError(f"fractions must sum to 1, got {fractions} (sum {sum(fractions):g})")
    return fractions


@validate_params({"chunks": [Chunks]}, prefer_skip_nested_validation=True)
def chunk_gap(chunks):
    """The :class:`BlockedKFold` ``gap`` that makes folds of ``chunks`` disjoint in frames.

    The smallest number of chunks to leave out on each side of a test block so that no
    training chunk shares a query or a reference frame with a test chunk. For evenly spaced
    windows of ``size`` frames every ``step`` frames it is ``ceil(size / step) - 1``
    (14 for the paper's 75 / 5).

    Parameters
    ----------
    chunks : Chunks
        The chunks the folds will split, in route order.

    Returns
    -------
    gap : int

    Examples
    --------
    >>> from skvprseq import chunk_gap, make_chunks
    >>> chunk_gap(make_chunks(1000, size=75, step=5))
    14
    >>> chunk_gap(make_chunks(1000, size=75, step=75))
    0
    """
    reach = 1
    for starts, size in (
        (chunks.query_start, chunks.query_size),
        (chunks.reference_start, chunks.reference_size),
    ):
        if np.any(np.diff(starts) < 0):
            raise ValueError("chunks must be in route order (non-decreasing starts)")
        # Chunk i overlaps every later chunk that starts before its window ends.
        first_disjoint = np.searchsorted(starts, starts + size, side="left")
        reach = max(reach, int(np.max(first_disjoint - np.arange(len(starts)), initial=1)))
    return reach - 1


class BlockedKFold(BaseCrossValidator):
    """K-fold over ordered chunks: contiguous test blocks, with a gap purged from training.

    Fold ``k`` tests a contiguous block of chunks (the first ``n_samples % n_splits`` blocks
    are one chunk longer, as in :class:`~sklearn.model_selection.KFold` without shuffling).
    Training uses every other chunk except the ``gap`` chunks on each side of the test
    block, so the windows that overlap the test windows do not leak into training.

    .. warning::
       Consecutive chunks overlap (75-frame windows every 5 frames share 70 frames), so a
       shuffled :class:`~sklearn.model_selection.KFold` over chunks puts near-copies of
       every test chunk into training and overstates the score. Use ``gap = ceil(size /
       step) - 1`` (see :func:`chunk_gap`) to make the folds disjoint in frames.

    Parameters
    ----------
    n_splits : int, default=5
        Number of folds, at least 2.
    gap : int, default=0
        Chunks left out of training on each side of the test block.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import BlockedKFold
    >>> for train, test in BlockedKFold(3, gap=1).split(np.zeros((9, 1))):
    ...     print(train.tolist(), test.tolist())
    [4, 5, 6, 7, 8] [0, 1, 2]
    [0, 1, 7, 8] [3, 4, 5]
    [0, 1, 2, 3, 4] [6, 7, 8]
    """

    _parameter_constraints = {
        "n_splits": [StrictInterval(Integral, 2, None, closed="left")],
        "gap": [NON_NEGATIVE_INT],
    }

    def __init__(self, n_splits=5, *, gap=0):
        self.n_splits = n_splits
        self.gap = gap

    def _check_params(self):
        # When used, not in __init__, as an estimator's parameters are.
        validate_parameter_constraints(
            self._parameter_constraints,
            {"n_splits": self.n_splits, "gap": self.gap},
            caller_name=type(self).__name__,
        )
        return int(self.n_splits), int(self.gap)

    def get_n_splits(self, X=None, y=None, groups=None):
        """The number of folds, ``n_splits``.

        Parameters
        ----------
        X, y, groups : ignored
            Present for API consistency.

        Returns
        -------
        n_splits : int
            The number of folds.
        """
        return self._check_params()[0]

    def split(self, X, y=None, groups=None):
        """Yield ``(train, test)`` index arrays, test blocks in route order.

        Parameters
        ----------
        X : array-like or sequence of length n_samples
            Only its length is used (3-D chunk windows are fine).
        y, groups : ignored
            Present for API consistency.

        Yields
        ------
        train, test : ndarray of int64
        """
        n_splits, gap = self._check_params()
        n_rows = n_samples(X)
        if n_splits > n_rows:
            raise ValueError(f"n_splits={n_splits} is larger than the number of samples ({n_rows})")
        sizes = np.full(n_splits, n_rows // n_splits, dtype=np.int64)
        sizes[: n_rows % n_splits] += 1
        stops = np.cumsum(sizes)
        indices = np.arange(n_rows, dtype=np.int64)
        for start, stop in zip(stops - sizes, stops):
            train = np.concatenate([indices[: max(start - gap, 0)], indices[stop + gap :]])
            if train.size == 0:
                raise ValueError(
                    f"gap={gap} leaves no training chunks around the test block "
                    f"[{start}, {stop}) of {n_rows}; use a smaller gap or fewer splits"
                )
            yield train, indices[start:stop]
