"""Local contrast enhancement of frame similarities (SeqSLAM's normalization).

Each similarity ``S[i, j]`` becomes ``(S[i, j] - mu) / sigma``, the mean and the population
standard deviation of ``S[i, j']`` over the references ``|j' - j| <= R`` inside the reference
traverse (``sigma == 0`` gives 0). It reads only query ``i``'s own row, so it is causal: the
online localizer applies it frame by frame, the sweep to its bands, through the same function.
"""

import numpy as np

from .._constraints import POSITIVE_INT
from .._validation import check_value


def check_enhance(enhance, n_reference):
    """``enhance`` as None or an int radius in ``[1, n_reference - 1]``: the parameter's
    constraint again (a caller that skips nested validation would let 0 through), and the
    bound that depends on the reference."""
    if enhance is None:
        return None
    enhance = check_value(enhance, POSITIVE_INT, "enhance")
    if enhance >= n_reference:
        raise ValueError(
            f"enhance must be shorter than the reference traverse ({n_reference} frames), "
            f"got {enhance}: the contrast window would hold every reference frame"
        )
    return enhance


def enhance_rows(raw, first_reference, n_reference, radius):
    """Contrast-enhanced similarities of rows of consecutive reference frames.

    Parameters
    ----------
    raw : ndarray of float32, shape (n_rows, width + 2 * radius)
        ``raw[a, u]`` is the similarity of row ``a``'s query frame to the reference frame
        ``first_reference[a] + u``; values for references outside the traverse are ignored.
    first_reference : int or ndarray of int, shape (n_rows,)
        The reference frame of each row's column 0 (may be negative).
    n_reference : int
        Frames of the reference traverse.
    radius : int
        ``R``: the references ``|j' - j| <= R`` around each one set its mean and spread.

    Returns
    -------
    enhanced : ndarray of float32, shape (n_rows, width)
        ``enhanced[a, t]`` for the reference ``first_reference[a] + radius + t``; 0 where that
        reference lies outside the traverse.

    Notes
    -----
    Each value is computed from its own ``2 R + 1`` neighbours, added in one fixed order
    (the differences to the centre value, in float32, whose mean and mean square give the
    spread without cancelling), so it does not depend on how the similarities were cut into
    rows and blocks: the sweep and the localizer compute equal values from equal
    similarities. ``O(R)`` per value.
    """
    n_rows, padded = raw.shape
    width = padded - 2 * radius
    first = np.broadcast_to(np.asarray(first_reference, dtype=np.int64), (n_rows,))
    centre = raw[:, radius : radius + width]
    total = np.zeros((n_rows, width), dtype=np.float32)
    square = np.zeros((n_rows, width), dtype=np.float32)
    references = first[:, None] + np.arange(padded)
    inside = (references >= 0) & (references < n_reference)
    partial = not inside.all()
    count = np.zeros((n_rows, width), dtype=np.float32) if partial else np.float32(2 * radius + 1)
    for shift in range(2 * radius + 1):
        difference = raw[:, shift : shift + width] - centre
        if partial:
            ok = inside[:, shift : shift + width]
            difference *= ok  # outside the traverse: no term
            count += ok
        total += difference
        difference *= difference
        square += difference
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count
        variance = square / count - mean * mean
    spread = np.sqrt(np.maximum(variance, 0, out=variance), out=variance)
    # (S - mu) / sigma, with mu = S + the mean difference to S.
    enhanced = np.divide(-mean, spread, out=np.zeros_like(mean), where=spread > 0)
    if partial:
        enhanced[~inside[:, radius : radius + width]] = 0
    return enhanced
