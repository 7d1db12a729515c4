"""Chunks for a route too short for the paper's 75 frames every 5: the largest windows that
still leave the protocol its split and its tuning.

The rule (the user guide's real-routes page has the measurements): keep 75 every 5 when they
leave enough calibration chunks for the blocked folds of the tuning; otherwise the largest
chunk size from 75 down to ``MIN_CHUNK_SIZE`` and, for it, the largest step from 5 down to 1
that does; on a route too short even for that, ``MIN_CHUNK_SIZE`` frames every frame,
untuned, as long as the split has its parts. The protocol imports
:func:`short_route_chunks`; its callers validate.
"""

import math

from ._splits import PAPER_FRACTIONS

DEFAULT_CHUNK_SIZE, DEFAULT_STEP = 75, 5
# A chunk's recall is a fraction of its query frames: below 10 frames it moves in steps of
# more than 10 points, and the required length of a chunk becomes a coin toss.
MIN_CHUNK_SIZE = 10


def _parts(n_query, size, step, fractions):
    """``(n_chunks, n_calibration, gap)`` of windows of ``size`` every ``step``, or None
    when they leave the split a part empty (or fewer than 2 training chunks).

    Counted, not built: a route of a billion frames is asked about too, and the counts of
    make_chunks, paper_split and chunk_gap for evenly spaced windows have closed forms
    (the tests check them against the functions).
    """
    n_chunks = (n_query - size) // step + 1 if n_query >= size else 0
    if n_chunks < 3:
        return None
    n_train = int(fractions[0] * n_chunks)
    n_calibration = int((fractions[0] + fractions[1]) * n_chunks)
    if n_train < 2 or n_calibration == n_train or n_calibration == n_chunks:
        return None
    return n_chunks, n_calibration, math.ceil(size / step) - 1


def _tunes(n_query, size, step, fractions):
    from ._protocol import blocked_folds  # the tuning's own rule for enough chunks

    parts = _parts(n_query, size, step, fractions)
    return parts is not None and blocked_folds(parts[1], parts[2]) is not None


def short_route_chunks(n_query, fractions=PAPER_FRACTIONS):
    """``(size, step, note)`` of the chunks for a route of ``n_query`` query frames: the
    paper's 75 and 5 with ``note`` None, or the rule's choice and a sentence saying why.

    Raises ValueError when no chunks leave the split its parts.
    """
    if _tunes(n_query, DEFAULT_CHUNK_SIZE, DEFAULT_STEP, fractions):
        return DEFAULT_CHUNK_SIZE, DEFAULT_STEP, None
    default = _parts(n_query, DEFAULT_CHUNK_SIZE, DEFAULT_STEP, fractions)
    why = (
        f"the {n_query} query frames are too few for the default chunks of "
        f"{DEFAULT_CHUNK_SIZE} every {DEFAULT_STEP} ("
        + (
            "too few chunks for the split"
            if default is None
            else f"{default[0]} chunks, {default[1]} to calibrate on: too few to tune"
        )
        + ")"
    )
    for size in range(DEFAULT_CHUNK_SIZE, MIN_CHUNK_SIZE - 1, -1):
        for step in range(DEFAULT_STEP, 0, -1):
            if _tunes(n_query, size, step, fractions):
                n_chunks, n_calibration, _ = _parts(n_query, size, step, fractions)
                return (
                    size,
                    step,
                    f"Chunks of {size} frames every {step} chosen: {why}; they give {n_chunks} "
                    f"chunks, {n_calibration} to calibrate and tune on (give chunk_size and "
                    "step to choose).",
                )
    parts = _parts(n_query, MIN_CHUNK_SIZE, 1, fractions)
    if parts is None:
        raise ValueError(
            f"{n_query} query frames are too few for the train/validation/test split with "
            f"chunks of at least {MIN_CHUNK_SIZE} frames; use a longer route"
        )
    return (
        MIN_CHUNK_SIZE,
        1,
        f"Chunks of {MIN_CHUNK_SIZE} frames every 1 chosen: {why}, and too few for any "
        f"chunks of at least {MIN_CHUNK_SIZE} frames to tune; they give {parts[0]} chunks, "
        f"{parts[1]} to calibrate on (give chunk_size and step to choose).",
    )


def chunk_geometry(n_query, chunk_size, step, fractions):
    """``(size, step, note)``: the sizes given (None: the default, 75 or 5), or the rule's
    choice when neither is given."""
    if chunk_size is None and step is None:
        return short_route_chunks(n_query, fractions)
    size = DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size
    return size, DEFAULT_STEP if step is None else step, None
