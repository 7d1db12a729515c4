"""The matching settings the protocol chooses on the calibration part of a route: whether to
search velocities (traverses driven at different speeds) and whether to enhance contrast.

Neither is free: on frame-aligned traverses a velocity search lets wrong trajectories compete
with the straight one, and contrast enhancement costs single frames their absolute
similarity. So the protocol measures them, as it measures everything it chooses, on the
calibration chunks only.
"""

import numpy as np

from ..engine._chunks import Chunks
from ..engine._contrast import check_enhance
from ..engine._grid_rules import operating_curve
from ..engine._sequences import check_velocities
from ..engine._sweep import sequence_sweep

AUTO = "auto"
# The velocities searched when the protocol tries a search: reference frames per query
# frame, relative to ref_scale, spaced evenly in ratio (0.6 to 1.6: the speed changes of the
# real routes of benchmarks/bench_real_routes.py). The user guide's real-routes page has the
# measurements.
VELOCITY_SEARCH = (0.6, 0.8, 1.0, 1.25, 1.6)
# The contrast window the protocol tries (SeqSLAM's is 10 frames wide; a radius of 10
# measured better than 5 at long lengths on the real routes).
CONTRAST_RADIUS = 10
# A setting that costs more is chosen only when its mean Sects % over the fixed lengths
# beats the cheaper one's by this many points: less is within the calibration's noise.
MIN_GAIN = 1.0


def check_setting(value, check, name):
    """``value`` as ``"auto"`` or through ``check``."""
    if isinstance(value, str) and value == AUTO:
        return AUTO
    if isinstance(value, str):
        raise ValueError(f"{name} must be 'auto' or a value, got {value!r}")
    return check(value)


def candidates(velocities, enhance):
    """The ``(velocities, enhance)`` settings to try, cheapest first: ``"auto"`` tries without
    and with (straight sequences or :data:`VELOCITY_SEARCH`; no enhancement or
    :data:`CONTRAST_RADIUS`)."""
    velocity_options = [(1.0,), VELOCITY_SEARCH] if velocities == AUTO else [velocities]
    enhance_options = [None, CONTRAST_RADIUS] if enhance == AUTO else [enhance]
    return [
        (tuple(float(v) for v in v_option), e_option)
        for v_option in velocity_options
        for e_option in enhance_options
    ]


def describe(velocities, enhance, *, short=False):
    """A setting in words, for the report (``short``: a label among candidates)."""
    straight = np.array_equal(velocities, [1.0])
    if short:
        parts = [] if straight else ["velocities"]
        parts += [] if enhance is None else [f"enhancement {enhance}"]
        return " + ".join(parts) or "straight"
    searched = "velocities " + ", ".join(f"{v:g}" for v in velocities)
    contrast = "no contrast enhancement" if enhance is None else f"contrast radius {enhance}"
    return f"{'straight sequences' if straight else searched}, {contrast}"


def choose(
    query,
    reference,
    ground_truth,
    chunks,
    calibration,
    *,
    target_recall,
    velocities,
    enhance,
    **sweep_options,
):
    """The settings among :func:`candidates` with the largest mean Sects % over the fixed
    lengths on the calibration chunks (a costlier one only by :data:`MIN_GAIN` points).

    Returns ``(velocities, enhance, summary)``; the summary (None when there was nothing to
    choose) lists every candidate's mean Sects % for the report.
    """
    options = candidates(velocities, enhance)
    if len(options) == 1:
        return (*options[0], None)
    part: Chunks = chunks[calibration]
    tried = []
    for candidate_velocities, candidate_enhance in options:
        sweep = sequence_sweep(
            query,
            reference,
            ground_truth,
            part,
            velocities=candidate_velocities,
            enhance=candidate_enhance,
            **sweep_options,
        )
        curve = operating_curve(sweep.recall, target_recall)
        tried.append(
            {
                "velocities": list(candidate_velocities),
                "enhance": candidate_enhance,
                "mean_sects": float(curve.mean()),
            }
        )
    best = tried[0]
    for candidate in tried[1:]:
        if candidate["mean_sects"] > best["mean_sects"] + MIN_GAIN:
            best = candidate
    summary = {
        "criterion": "mean Sects % of the fixed lengths on the calibration chunks",
        "min_gain": MIN_GAIN,
        "candidates": tried,
    }
    return tuple(best["velocities"]), best["enhance"], summary


def check_velocities_setting(velocities):
    return check_setting(velocities, lambda v: tuple(check_velocities(v).tolist()), "velocities")


def check_enhance_setting(enhance, n_reference):
    return check_setting(enhance, lambda e: check_enhance(e, n_reference), "enhance")
