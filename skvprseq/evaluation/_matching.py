"""The matching settings the protocol chooses on the calibration part of a route: whether to
search velocities (traverses driven at different speeds: five of them, or every velocity each
length tells apart over a speed range) and whether to enhance contrast.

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
from ..engine._speed_range import BOTH_GIVEN, check_speed_range
from ..engine._sweep import sequence_sweep

AUTO = "auto"
# The velocities searched when the protocol tries a search: reference frames per query
# frame, relative to ref_scale, spaced evenly in ratio (0.6 to 1.6: the speed changes of the
# real routes of benchmarks/bench_real_routes.py). The user guide's real-routes page has the
# measurements.
VELOCITY_SEARCH = (0.6, 0.8, 1.0, 1.25, 1.6)
# The speed range the protocol tries beside them: every velocity e / (L - 1) between the same
# bounds, the resolution a sequence of L frames has (1.6 to 1.8 times the cost of the five).
SPEED_RANGE_SEARCH = (0.6, 1.6)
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


def candidates(velocities, enhance, speed_range=None):
    """The ``(velocities, speed_range, enhance)`` settings to try, cheapest first:
    ``"auto"`` velocities try straight sequences, :data:`VELOCITY_SEARCH` and
    :data:`SPEED_RANGE_SEARCH`; ``"auto"`` enhancement none and :data:`CONTRAST_RADIUS`. A
    given ``speed_range`` is the only velocity setting."""
    if speed_range is not None:
        velocity_options = [(None, tuple(speed_range))]
    elif velocities == AUTO:
        velocity_options = [((1.0,), None), (VELOCITY_SEARCH, None), (None, SPEED_RANGE_SEARCH)]
    else:
        velocity_options = [(velocities, None)]
    enhance_options = [None, CONTRAST_RADIUS] if enhance == AUTO else [enhance]
    return [
        (
            None if v_option is None else tuple(float(v) for v in v_option),
            r_option,
            e_option,
        )
        for v_option, r_option in velocity_options
        for e_option in enhance_options
    ]


def describe(velocities, enhance, *, short=False, speed_range=None):
    """A setting in words, for the report (``short``: a label among candidates)."""
    straight = speed_range is None and np.array_equal(velocities, [1.0])
    if short:
        if speed_range is not None:
            parts = ["speed range"]
        else:
            parts = [] if straight else ["velocities"]
        parts += [] if enhance is None else [f"enhancement {enhance}"]
        return " + ".join(parts) or "straight"
    if speed_range is not None:
        lo, hi = speed_range
        searched = f"speed range {lo:g} to {hi:g} (every end offset of each length)"
    else:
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
    speed_range=None,
    **sweep_options,
):
    """The settings among :func:`candidates` with the largest mean Sects % over the fixed
    lengths on the calibration chunks (a costlier one only by :data:`MIN_GAIN` points).

    Returns ``(velocities, speed_range, enhance, summary)`` (one of the first two None); the
    summary (None when there was nothing to choose) lists every candidate's mean Sects % for
    the report.
    """
    options = candidates(velocities, enhance, speed_range)
    if len(options) == 1:
        return (*options[0], None)
    part: Chunks = chunks[calibration]
    tried = []
    for candidate_velocities, candidate_range, candidate_enhance in options:
        sweep = sequence_sweep(
            query,
            reference,
            ground_truth,
            part,
            velocities=candidate_velocities,
            speed_range=candidate_range,
            enhance=candidate_enhance,
            **sweep_options,
        )
        curve = operating_curve(sweep.recall, target_recall)
        tried.append(
            {
                "velocities": None if candidate_velocities is None else list(candidate_velocities),
                "speed_range": None if candidate_range is None else list(candidate_range),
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
    chosen_velocities = None if best["velocities"] is None else tuple(best["velocities"])
    chosen_range = None if best["speed_range"] is None else tuple(best["speed_range"])
    return chosen_velocities, chosen_range, best["enhance"], summary


def check_velocities_setting(velocities):
    return check_setting(velocities, lambda v: tuple(check_velocities(v).tolist()), "velocities")


def check_speed_range_setting(speed_range, velocities):
    """A speed range (None: none), given only where ``velocities`` is left to ``"auto"``."""
    if speed_range is None:
        return None
    if not (isinstance(velocities, str) and velocities == AUTO):
        raise ValueError(BOTH_GIVEN)
    return check_speed_range(speed_range)


def check_enhance_setting(enhance, n_reference):
    return check_setting(enhance, lambda e: check_enhance(e, n_reference), "enhance")
