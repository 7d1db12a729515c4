"""Forward validation of a coverage promise inside the calibration part (rolling origin).

A promise calibrated on one stretch of route is only worth what it keeps on the next one.
The calibration chunks are cut into consecutive stretches; each step calibrates on the
stretches so far, with the estimator's own rule, and checks the next stretch, as the
deployment will check the test part. The steps reuse what the fitted estimator recorded
(``coverage_``: per setting and chunk, whether the chunk meets the target and the length it
uses), so nothing is refitted; for :class:`SeqLengthModulator` that table holds out-of-fold
predictions, so only the offset is calibrated forward, not the network.
"""

from itertools import pairwise

from ..model._coverage import choose_setting, stretch_edges

# Stretches of the calibration part: 4 give 3 forward steps, the first calibrated on a
# quarter of it (about 3 independent windows on the Nordland half).
FORWARD_STRETCHES = 4
# Points below 100 * coverage within which a step counts as kept: a stretch holds only a
# few independent windows, so its Sects % moves in steps of several points.
FORWARD_TOLERANCE = 5.0


def forward_check(record, coverage, *, n_stretches=FORWARD_STRETCHES, tolerance=FORWARD_TOLERANCE):
    """Calibrate on stretches ``1..k`` of the calibration chunks, check stretch ``k + 1``.

    Parameters
    ----------
    record : dict
        An estimator's ``coverage_``: ``met`` and ``chunk_length`` (settings x chunks, in
        route order), ``block_size`` and ``confidence_level``.
    coverage : float
        The coverage asked, in (0, 1].
    n_stretches : int, default=4
        At most this many stretches, each of at least ``MIN_WINDOWS`` = 2 blocks (fewer
        on a short calibration part).
    tolerance : float, default=5.0
        Points below ``100 * coverage`` that a checked stretch may fall and still count.

    Returns
    -------
    forward : dict or None
        ``steps`` (per step: the chunks ``calibrated_on`` and ``checked_on``, whether the
        bound and worst stretch ``supported`` the coverage there, the ``setting`` chosen,
        the checked stretch's ``sects`` and whether it ``kept`` the promise), ``kept`` and
        ``n_steps``, and ``tolerance``. None where the calibration part holds fewer than two
        stretches.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq.evaluation._forward import forward_check
    >>> met = np.array([[True] * 60 + [False] * 20, [True] * 80])  # length 1, length 3
    >>> cost = np.repeat([[1.0], [3.0]], 80, axis=1)
    >>> record = {"met": met, "chunk_length": cost, "block_size": 5, "confidence_level": 0.9}
    >>> forward = forward_check(record, 0.8)
    >>> [step["setting"] for step in forward["steps"]], forward["kept"], forward["n_steps"]
    ([0, 0, 0], 2, 3)
    """
    met, cost = record["met"], record["chunk_length"]
    block_size, level = record["block_size"], record["confidence_level"]
    edges = stretch_edges(met.shape[1], block_size, n_stretches)
    if len(edges) < 3:
        return None
    steps = []
    for seen, stop in pairwise(edges[1:]):
        best, supported, _ = choose_setting(
            met[:, :seen],
            cost[:, :seen],
            coverage,
            block_size=block_size,
            confidence_level=level,
        )
        sects = 100.0 * float(met[best, seen:stop].mean())
        steps.append(
            {
                "calibrated_on": int(seen),
                "checked_on": int(stop - seen),
                "supported": bool(supported),
                "setting": best,
                "sects": sects,
                "kept": bool(sects >= 100.0 * coverage - tolerance - 1e-9),
            }
        )
    return {
        "steps": steps,
        "kept": sum(step["kept"] for step in steps),
        "n_steps": len(steps),
        "tolerance": tolerance,
    }
