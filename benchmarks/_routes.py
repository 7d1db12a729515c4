"""Real routes made from the Nordland half: the winter traverse driven at other speeds, at
another frame rate, thinned by distance, or started elsewhere, against the summer traverse.

Frame ``k`` of winter and of summer show the same place, so a query built from winter frames
at chosen places ``p(t)`` has its ground truth by construction: references within 2 frames of
``p(t)``. Positions are in reference frames (one unit per summer frame); a GPS prior adds
noise to them.
"""

from dataclasses import dataclass

import numpy as np

import skvprseq as sv


@dataclass
class Route:
    """A query/reference pair made from the Nordland half, with what a user would know."""

    name: str
    query: np.ndarray
    reference: np.ndarray
    ground_truth: object
    place: np.ndarray  # the reference position of each query frame (fractional)
    ref_scale: float  # the mean reference frames per query frame a user would assume
    query_xy: np.ndarray  # noisy positions (GPS), in reference frames
    reference_xy: np.ndarray


def _truth(place, n_reference, tolerance=2):
    rows = np.repeat(np.arange(len(place)), 2 * tolerance + 1)
    cols = (
        np.round(place).astype(np.int64)[:, None] + np.arange(-tolerance, tolerance + 1)
    ).ravel()
    inside = (cols >= 0) & (cols < n_reference)
    return sv.as_ground_truth(np.c_[rows[inside], cols[inside]], len(place), n_reference)


def _route(name, winter, summer, place, ref_scale, rng, gps_noise=3.0):
    frames = np.clip(np.round(place).astype(np.int64), 0, len(winter) - 1)
    xy = np.c_[place, np.zeros(len(place))]
    return Route(
        name,
        winter[frames],
        summer,
        _truth(place, len(summer)),
        place,
        ref_scale,
        xy + rng.normal(scale=gps_noise, size=xy.shape) * [1, 0],
        np.c_[np.arange(len(summer), dtype=np.float64), np.zeros(len(summer))],
    )


def speed_profile(n_places, low=0.6, high=1.6, period=300):
    """Places visited by a query whose speed (reference frames per query frame) swings
    smoothly between ``low`` and ``high``."""
    middle, swing = (low + high) / 2, (high - low) / 2
    place, t = [0.0], 0
    while True:
        speed = middle + swing * np.sin(2 * np.pi * t / period)
        if place[-1] + speed > n_places - 1:
            return np.array(place)
        place.append(place[-1] + speed)
        t += 1


def make_routes(winter, summer, seed=0):
    """The routes of the benchmark, from the winter (query) and summer (reference) descriptors."""
    rng = np.random.default_rng(seed)
    n = len(summer)
    varied = speed_profile(n)
    routes = [
        _route("aligned (the Nordland half)", winter, summer, np.arange(n, dtype=float), 1.0, rng),
        _route("speed 0.6..1.6", winter, summer, varied, float(np.mean(np.diff(varied))), rng),
        _route("reference at twice the frame rate", winter, summer, np.arange(0, n, 2.0), 2.0, rng),
        _route("started 300 frames in", winter, summer, np.arange(300, n, dtype=float), 1.0, rng),
    ]
    # A camera recording 6 to 10 frames per reference frame of distance (a fast frame rate at
    # a varying speed, 0.1 to 0.17 reference frames per frame), as it is, and thinned to one
    # frame per reference frame of distance by its odometry, as the paper samples at 1 m.
    fast = speed_profile(n, low=0.1, high=0.17)
    # As recorded: 13000 frames, whose windows of 75 reference frames hold 560 query frames
    # (a sequence of 21 frames spans 3 places).
    scale = float(np.mean(np.diff(fast)))
    routes.append(_route("fast camera (0.1..0.17)", winter, summer, fast, scale, rng))
    thinned = fast[sv.resample_by_distance(np.c_[fast, np.zeros(len(fast))], 1.0)]
    scale = float(np.mean(np.diff(thinned)))
    routes.append(_route("fast camera, thinned by distance", winter, summer, thinned, scale, rng))
    return routes
