"""The windows a deployed localizer will search, simulated causally, as the protocol's chunks:
calibrating the length rules inside the prior a robot has (its own track, or none).

Definitions: def-deployed-windows.
"""

import numpy as np

from ..engine._chunks import Chunks, make_chunks

__all__ = ["DEPLOYED", "deployed_chunks", "simulated_windows"]

# The priors a robot has without ground truth or positions.
DEPLOYED = ("tracked", "global")


def simulated_windows(
    query,
    reference,
    *,
    length,
    velocities,
    ref_scale,
    metric,
    enhance,
    track_window,
    speed_range=None,
):
    """The window ``(start, stop)`` each query frame gets from ``prior="track"``, run over the
    query traverse from its first frame with a fixed sequence ``length``; whether it was a
    tracked one; and the match the step made. (The localizer imports here, not with the
    package: it is the online part.)
    """
    from ..online import OnlineLocalizer

    localizer = OnlineLocalizer(
        reference,
        length=length,
        lengths=[length],
        velocities=velocities,
        speed_range=speed_range,
        ref_scale=ref_scale,
        metric=metric,
        enhance=enhance,
        prior="track",
        track_window=track_window,
    )
    tracker = localizer._tracker
    windows = np.empty((len(query), 2), dtype=np.int64)
    tracked = np.zeros(len(query), dtype=bool)
    matches = np.empty(len(query), dtype=np.int64)
    for t in range(len(query)):
        # The window the step is about to search: the tracker's, asked before the step.
        start, stop, tracked[t] = tracker.window()
        windows[t] = start, stop
        matches[t] = localizer.step(np.asarray(query[t])).reference
    return windows, tracked, matches


def deployed_chunks(prior, query, reference, *, size, step, ref_scale, **matching):
    """The chunks of ``windows="tracked"`` or ``"global"``.

    ``"global"``: every chunk's window is the whole reference. ``"tracked"``: the chunks'
    query windows are :func:`make_chunks`'s; each chunk's reference window holds
    ``round(size * ref_scale)`` frames centered on the median centre of the windows the
    simulated tracker searched for its queries (the whole reference counts as centered where
    the tracker's match was), shifted inside the reference. Returns the chunks and the share of
    query frames the simulation tracked (None for ``"global"``).
    """
    n_query, n_reference = len(query), len(reference)
    linear = make_chunks(
        n_query, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale
    )
    if prior == "global":
        chunks = Chunks(
            linear.query_start,
            np.zeros(len(linear), dtype=np.int64),
            size,
            n_reference,
            n_query,
            n_reference,
            ref_scale,
        )
        return chunks, None
    reference_size = round(size * ref_scale)
    windows, tracked, matches = simulated_windows(
        query, reference, ref_scale=ref_scale, track_window=reference_size, **matching
    )
    centres = np.where(tracked, (windows[:, 0] + windows[:, 1]) // 2, matches)
    starts = np.empty(len(linear), dtype=np.int64)
    for c, first in enumerate(linear.query_start.tolist()):
        centre = int(np.floor(np.median(centres[first : first + size])))
        starts[c] = min(max(centre - reference_size // 2, 0), n_reference - reference_size)
    chunks = Chunks(
        linear.query_start, starts, size, reference_size, n_query, n_reference, ref_scale
    )
    return chunks, float(tracked.mean())
