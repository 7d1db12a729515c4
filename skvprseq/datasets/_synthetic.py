"""Synthetic traverse pairs whose required sequence length varies for physical reasons."""

import math
import os
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
from scipy.ndimage import gaussian_filter1d, uniform_filter1d
from sklearn.utils import check_random_state

from .._compat import StrOptions, validate_params
from .._constraints import FRACTION, NON_NEGATIVE_INT, StrictInterval
from ..engine._ground_truth import ground_truth_from_tolerance

# The descriptor is a flattened ``channels x rows x columns`` feature map, as a CNN layer's.
GRID_ROWS, GRID_COLUMNS = 4, 8
N_CELLS = GRID_ROWS * GRID_COLUMNS
FEATURE_KINDS = ("place", "dynamic", "misleading")

# Latent scenery processes per image column, and clutter processes per clutter kind.
N_SCENERY = 16
N_CLUTTER = 8
# Groups of misleading channels (vegetation, sky, water, ...), each busy on its own stretches.
N_MISLEADING_GROUPS = 4
# Scenery position offset between the leftmost and the rightmost image column (parallax).
PARALLAX = 0.5
# Place-field samples per scenery correlation length.
GRID_DENSITY = 8
# Frames a stretch takes to move its scenery by one correlation length, from the poorest to
# the richest stretch (the scenery rate is the inverse), and the strength of its structure.
CHANGE_FRAMES = (26.0, 8.0)
TEXTURE_RANGE = (0.22, 0.8)
# Log-normal spread of both around the value richness sets.
JITTER = 0.2
# Largest place-independent background activation of a place cell.
BACKGROUND = 3.0
MIN_SEGMENT_LENGTH = 30
# Frames over which stretch properties blend into each other at a boundary.
TRANSITION = 15
# Correlation lengths, in frames, of transient clutter and of the query conditions.
DYNAMIC_LENGTH = 2.0
MISLEADING_LENGTH = 6.0
CONDITION_LENGTH = 150.0
# Multiplier of the query noise and shift at the mildest and at the harshest conditions.
CONDITION_RANGE = (0.7, 1.3)
MISLEADING_ACTIVITY = (0.05, 1.0)
CLUTTER_SCALE = 0.05
REFERENCE_NOISE = 0.02
# Descriptor length the noise levels are quoted for.
NOISE_FEATURES = 1024
# Rows generated at a time: bounds the temporaries at Nordland size and fixes the random
# stream, so the output does not depend on memory.
BLOCK_ROWS = 1024


@dataclass(frozen=True)
class _Difficulty:
    noise: float
    shift: float
    target_recall: float


# Query sensor noise (log-sd of the log-normal factor, at 1024 features), season/illumination
# shift (mixing weight of a second, query-only scenery field) and the target Recall@1 at
# which the required lengths of the default chunking (75 frames, step 5) spread widely over
# the 1..21 grid (measured over seeds in benchmarks/bench_synthetic.py).
DIFFICULTIES = {
    "easy": _Difficulty(noise=0.45, shift=0.02, target_recall=0.8),
    "medium": _Difficulty(noise=0.6, shift=0.03, target_recall=0.7),
    "hard": _Difficulty(noise=0.8, shift=0.04, target_recall=0.6),
}


@dataclass(frozen=True, eq=False)
class TraversePair:
    """A synthetic query/reference traverse pair and the latent truth that generated it.

    Made by :func:`make_traverse_pair`; every per-frame array is indexed by frame (the two
    traverses are index-aligned: query frame ``i`` was taken where reference frame ``i`` was).

    Attributes
    ----------
    query, reference : ndarray of float32, shape (n_frames, n_features)
        Non-negative descriptors in traverse order.
    ground_truth : scipy.sparse.csr_array of bool, shape (n_frames, n_frames)
        Query ``i`` matches the references ``|i - j| <= tolerance``.
    scenery_rate : ndarray of float64, shape (n_frames,)
        How fast the scenery changes, in scenery correlation lengths per frame.
    texture : ndarray of float64, shape (n_frames,)
        Strength of the place structure against the background, in (0, 1]; low on
        feature-poor stretches.
    query_condition : ndarray of float64, shape (n_frames,)
        The query's conditions ``c``, in (0, 1): higher is harsher (more noise, more
        appearance change). They leave no trace in the reference.
    segment : ndarray of int64, shape (n_frames,)
        Index of the stretch (segment of constant scenery properties) each frame belongs to.
    feature_kind : ndarray of str, shape (n_features,)
        ``"place"`` (follows the scenery), ``"dynamic"`` (transient clutter, unrelated to
        the place) or ``"misleading"`` (clutter whose activity changes from stretch to
        stretch independently of the scenery).
    difficulty : str
        The difficulty preset the query was generated with.
    recommended_target_recall : float
        A target Recall@1 at which, with the default chunking, the required lengths spread
        over the whole default length grid.
    tolerance : int
        Frames either side of the aligned reference that count as correct.
    """

    query: np.ndarray
    reference: np.ndarray
    ground_truth: object
    scenery_rate: np.ndarray
    texture: np.ndarray
    query_condition: np.ndarray
    segment: np.ndarray
    feature_kind: np.ndarray
    difficulty: str
    recommended_target_recall: float
    tolerance: int

    @property
    def place_features(self):
        """Boolean mask of the features that carry place structure, shape (n_features,)."""
        return self.feature_kind == "place"

    def __repr__(self):
        n_frames, n_features = self.query.shape
        return (
            f"TraversePair(n_frames={n_frames}, n_features={n_features}, "
            f"difficulty={self.difficulty!r}, n_place_features={int(self.place_features.sum())}, "
            f"n_segments={int(self.segment[-1]) + 1}, "
            f"recommended_target_recall={self.recommended_target_recall})"
        )


def _smooth_processes(rng, n_points, n_series, length):
    """Unit-variance stationary Gaussian processes with a Gaussian correlation of ``length``."""
    pad = math.ceil(4 * length) + 1
    white = rng.standard_normal((n_points + 2 * pad, n_series))
    smooth = gaussian_filter1d(white, length, axis=0, mode="constant")[pad:-pad]
    impulse = np.zeros(2 * pad + 1)
    impulse[pad] = 1.0
    kernel = gaussian_filter1d(impulse, length, mode="constant")
    return smooth / np.sqrt(np.sum(kernel**2))


def _segments(rng, n_frames, mean_length):
    """Stretch index of every frame: exponential lengths of at least MIN_SEGMENT_LENGTH."""
    lengths = []
    total = 0
    while total < n_frames:
        length = MIN_SEGMENT_LENGTH + int(rng.exponential(max(mean_length - MIN_SEGMENT_LENGTH, 1)))
        lengths.append(length)
        total += length
    lengths[-1] -= total - n_frames
    if len(lengths) > 1 and lengths[-1] < MIN_SEGMENT_LENGTH:
        last = lengths.pop()
        lengths[-1] += last
    return np.repeat(np.arange(len(lengths)), lengths)


def _per_frame(values, segment):
    """Per-stretch values as a per-frame profile that blends over TRANSITION frames."""
    return uniform_filter1d(values[segment], TRANSITION, mode="nearest")


def _log_uniform(rng, bounds, size):
    low, high = np.log(bounds)
    return np.exp(rng.uniform(low, high, size))


def _interpolate(field, position):
    """Linear interpolation of ``field`` (grid, series) at fractional grid ``position``."""
    index = np.minimum(position.astype(np.int64), len(field) - 2)
    fraction = (position - index)[:, None]
    return field[index] * (1.0 - fraction) + field[index + 1] * fraction


class _Route:
    """Everything the two traverses share: the stretches, the scenery and the sensor layout."""

    def __init__(self, rng, n_frames, n_features, place_fraction, mean_segment_length):
        self.mean_segment_length = mean_segment_length
        self.segment = _segments(rng, n_frames, mean_segment_length)
        n_segments = int(self.segment[-1]) + 1
        # One "richness" per stretch sets both how fast the scenery changes and how much
        # structure it has (a town centre is both busy and textured, open country neither),
        # each with some independent jitter.
        richness = rng.random(n_segments)
        slow, fast = CHANGE_FRAMES
        frames = slow * (fast / slow) ** richness * np.exp(JITTER * rng.standard_normal(n_segments))
        low, high = TEXTURE_RANGE
        texture = low * (high / low) ** richness * np.exp(JITTER * rng.standard_normal(n_segments))
        rate = 1.0 / frames
        texture = np.minimum(texture, 1.0)
        self.rate = _per_frame(rate, self.segment)
        self.texture = _per_frame(texture, self.segment)
        # Scenery position: the route coordinate at which the place fields are read.
        self.position = np.cumsum(self.rate) - self.rate[0]
        self.column_shift = PARALLAX * (np.linspace(0.0, 1.0, GRID_COLUMNS) - 0.5)
        n_grid = math.ceil((self.position[-1] + PARALLAX + 1.0) * GRID_DENSITY) + 2
        self.scenery = _smooth_processes(rng, n_grid, N_SCENERY, GRID_DENSITY)
        self.season = _smooth_processes(rng, n_grid, N_SCENERY, GRID_DENSITY)
        self._layout(rng, n_features, place_fraction)

    def _layout(self, rng, n_features, place_fraction):
        n_channels = math.ceil(n_features / N_CELLS)
        n_place = min(max(round(place_fraction * n_channels), 1), n_channels)
        n_misleading = (n_channels - n_place) // 2
        kinds = np.repeat([0, 1, 2], [n_place, n_channels - n_place - n_misleading, n_misleading])
        channel_kind = rng.permutation(kinds)
        channel = np.arange(n_features) // N_CELLS
        column = np.arange(n_features) % N_CELLS % GRID_COLUMNS
        kind = channel_kind[channel]
        self.feature_kind = np.asarray(FEATURE_KINDS)[kind]

        # A channel is one filter: its cells share its response to the latent scenery up
        # to a cell-specific part (what that image region sees), and each column reads the
        # scenery at its own parallax shift.
        filters = rng.standard_normal((n_channels, N_SCENERY))
        response = filters[channel] + 0.5 * rng.standard_normal((n_features, N_SCENERY))
        response *= rng.uniform(0.5, 1.5, (n_features, 1)) / np.linalg.norm(
            response, axis=1, keepdims=True
        )
        clutter = rng.standard_normal((n_features, N_CLUTTER))
        clutter *= CLUTTER_SCALE / np.linalg.norm(clutter, axis=1, keepdims=True)
        n_latent = GRID_COLUMNS * N_SCENERY + (1 + N_MISLEADING_GROUPS) * N_CLUTTER
        weights = np.zeros((n_latent, n_features))
        for col in range(GRID_COLUMNS):
            place = np.flatnonzero((kind == 0) & (column == col))
            weights[col * N_SCENERY : (col + 1) * N_SCENERY, place] = response[place].T
        # Clutter latents: the dynamic set, then one set per misleading group.
        group = np.where(kind == 1, 0, 1 + np.arange(n_features) // N_CELLS % N_MISLEADING_GROUPS)
        for g in range(1 + N_MISLEADING_GROUPS):
            features = np.flatnonzero((kind != 0) & (group == g))
            start = GRID_COLUMNS * N_SCENERY + g * N_CLUTTER
            weights[start : start + N_CLUTTER, features] = clutter[features].T
        self.weights = weights.astype(np.float32)
        # Place cells also see a place-independent background (sky, road surface): the
        # place structure has to stand out against it, the more so the weaker it is.
        # Clutter cells sit near their threshold, so that their content switches them on
        # and off: they vary, but not with the place.
        bias = rng.normal(0.0, CLUTTER_SCALE / 2, n_features)
        place = kind == 0
        bias[place] = rng.normal(-0.2, 0.2, place.sum()) + rng.uniform(0.0, BACKGROUND, place.sum())
        self.bias = bias.astype(np.float32)

    def place_latents(self, shift):
        """Per-frame scenery seen by each image column, shape (n_frames, 8 * N_SCENERY)."""
        columns = []
        for offset in self.column_shift:
            grid_position = (self.position + PARALLAX + offset) * GRID_DENSITY
            scenery = _interpolate(self.scenery, grid_position)
            if shift is not None:
                scenery = np.sqrt(1.0 - shift**2)[:, None] * scenery + shift[:, None] * (
                    _interpolate(self.season, grid_position)
                )
            columns.append(scenery)
        return np.hstack(columns) * self.texture[:, None]


def _traverse(route, rng, shift, noise):
    """One traverse: scenery as seen in its conditions, its own clutter, ReLU, sensor noise."""
    n_frames, n_features = len(route.segment), route.weights.shape[1]
    # Noise levels are quoted for 1024 features. The place structure has the same number of
    # latent dimensions at any descriptor length, so a longer descriptor gets more noise per
    # feature (the variance of the log-normal factor grows with its length) and is not
    # easier to match: the difficulty does not depend on n_features.
    noise = np.sqrt(np.log1p(np.expm1(noise**2) * n_features / NOISE_FEATURES))
    # Misleading clutter (wind in vegetation, clouds) is busy or quiet on stretches of its
    # own, different for each group, on each day, and unrelated to the scenery's stretches.
    misleading = []
    for _ in range(N_MISLEADING_GROUPS):
        stretch = _segments(rng, n_frames, route.mean_segment_length)
        activity = _log_uniform(rng, MISLEADING_ACTIVITY, int(stretch[-1]) + 1)
        content = _smooth_processes(rng, n_frames, N_CLUTTER, MISLEADING_LENGTH)
        misleading.append(content * _per_frame(activity, stretch)[:, None])
    latents = np.hstack(
        [
            route.place_latents(shift),
            _smooth_processes(rng, n_frames, N_CLUTTER, DYNAMIC_LENGTH),
            *misleading,
        ]
    ).astype(np.float32)
    out = np.empty((n_frames, n_features), dtype=np.float32)
    for start in range(0, n_frames, BLOCK_ROWS):
        block = out[start : start + BLOCK_ROWS]
        np.matmul(latents[start : start + BLOCK_ROWS], route.weights, out=block)
        block += route.bias
        np.maximum(block, 0.0, out=block)
        # Log-normal multiplicative noise keeps the descriptor non-negative and its mean
        # unchanged, so noise alone never biases which reference matches best.
        sigma = noise[start : start + BLOCK_ROWS, None].astype(np.float32)
        factor = rng.standard_normal(block.shape, dtype=np.float32)
        factor *= sigma
        factor -= sigma**2 / 2
        np.exp(factor, out=factor)
        block *= factor
    return out


def _memory_bytes():
    """The machine's physical memory, or None where the platform does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def _check_fits_in_memory(n_frames, n_features):
    """Refuse, before any work, a pair whose two traverses alone exceed the machine's memory.

    Generating one would loop over its stretches and grow until the system ran out.
    """
    needed, available = 2 * n_frames * n_features * np.dtype(np.float32).itemsize, _memory_bytes()
    if available is not None and needed > available:
        raise ValueError(
            f"make_traverse_pair(n_frames={n_frames}, n_features={n_features}) needs "
            f"{needed / 2**30:,.1f} GiB for its two float32 traverses, more than the "
            f"{available / 2**30:,.1f} GiB of memory here: use fewer frames or features"
        )


def _seed_sequence(random_state):
    entropy = check_random_state(random_state).randint(np.iinfo(np.int32).max, size=4)
    return np.random.SeedSequence([int(value) for value in entropy])


# A pair's sizes (the command line's --frames and --features take the same): two frames make
# a route, and every cell of the place grid needs two features.
N_FRAMES = StrictInterval(Integral, 2, None, closed="left")
N_FEATURES = StrictInterval(Integral, 2 * N_CELLS, None, closed="left")


@validate_params(
    {
        "n_frames": [N_FRAMES],
        "n_features": [N_FEATURES],
        "difficulty": [StrOptions(set(DIFFICULTIES))],
        "place_fraction": [FRACTION],
        "mean_segment_length": [StrictInterval(Real, MIN_SEGMENT_LENGTH, None, closed="left")],
        "tolerance": [NON_NEGATIVE_INT],
        "random_state": ["random_state"],
    },
    prefer_skip_nested_validation=True,
)
def make_traverse_pair(
    n_frames=3000,
    n_features=1024,
    *,
    difficulty="medium",
    place_fraction=0.5,
    mean_segment_length=200,
    tolerance=2,
    random_state=None,
):
    """Generate a traverse pair whose required sequence length varies along the route.

    Both traverses drive the same route, frame for frame (index-aligned ground truth). The
    generative mechanism:

    **Stretches.** The route is a chain of stretches (at least 30 frames long, exponential
    beyond, mean ``mean_segment_length``), blended over 15 frames at the boundaries. Each
    stretch has a *richness* ``u ~ U(0, 1)`` (open country 0, a town centre 1) that sets,
    with independent log-normal jitter (sd 0.2), two properties:

    - the *scenery rate* ``r``: the scenery moves by one correlation length every
      ``26 (8/26)^u`` frames (26 frames on the poorest stretches, 8 on the richest);
    - the *texture* ``a = 0.22 (0.8/0.22)^u``: the strength of the place structure.

    Rich stretches change fast and are strongly structured, so every frame is distinctive;
    poor ones change slowly and are feature-poor, so neighbouring frames alias and only a
    long sequence separates them.

    **Descriptor.** The scenery is 16 stationary Gaussian processes ``z`` of unit
    correlation length over the scenery position ``x(t) = r(0) + ... + r(t)``. The
    descriptor is a flattened ``channels x 4 x 8`` feature map, like a CNN layer
    (HybridNet): ``ceil(n_features / 32)`` channels of 32 cells each. The cell in image
    column ``k`` of a place channel is ``ReLU(b + g + a(t) w . z(x(t) + d_k))``: its
    channel's filter ``w`` (plus a cell-specific part) applied to the scenery seen with a
    parallax shift ``d_k`` (-0.25 to 0.25 correlation lengths across the columns), on a
    place-independent background ``g ~ U(0, 3)`` (sky, road) that weak structure must
    stand out against; ``b ~ N(-0.2, 0.2)``. Only a ``place_fraction`` of the channels
    follow the scenery (``feature_kind == "place"``). The others are clutter, weak
    (``ReLU(b' + 0.05 v . y(t))``, ``b' ~ N(0, 0.025)``, so they switch on and off) and
    drawn anew for each traverse: ``"dynamic"`` channels see transient content (traffic;
    correlation 2 frames) of constant activity, ``"misleading"`` channels see content (wind
    in vegetation, clouds; 6 frames) whose activity changes 20-fold between stretches of
    their own (four groups of channels, each with its own stretches), so their variation
    changes along the route but says nothing about the place or about how hard it is; on
    a short calibration route it can line up with the scenery by chance.

    **Conditions.** Sensor noise multiplies every feature by a log-normal factor of mean 1
    and log-sd ``sigma`` (mean-preserving, so noise alone never biases which reference
    matches best, and the descriptor stays non-negative). The reference was recorded in
    good conditions: ``sigma = 0.02``. The query sees the route under conditions of
    severity ``s(t) = 0.7 + 0.6 c(t)``, with ``c`` a smooth random process in (0, 1)
    (correlation 150 frames; lighting, weather, shade) that leaves no trace in the
    reference: noise ``sigma = sigma_d s(t)``, and a season/illumination change that
    replaces a part ``kappa_d s(t)`` of the scenery by a second, query-only field.
    ``difficulty`` sets ``(sigma_d, kappa_d)``: "easy" (0.45, 0.02), "medium" (0.6, 0.03),
    "hard" (0.8, 0.04). The noise levels are quoted for 1024 features; a longer descriptor
    of the same scene gets proportionally more noise variance per feature, so the
    difficulty does not depend on ``n_features``.

    **What follows.** The length a chunk needs follows the richness of its stretch, which
    the reference shows (the per-feature standard deviation of the place features over a
    window, the paper's appearance variation, grows with ``r`` and ``a``), and the query
    conditions, which it does not. With the default chunking (``make_chunks(n_frames,
    size=75, step=5)``) and lengths (1, 3, ..., 21), at ``recommended_target_recall`` (0.8,
    0.7, 0.6 for "easy", "medium", "hard") about 40 % of the chunks need a single frame,
    about one in eight never reach the target (5 to 30 % depending on the seed; they are
    labelled with their best length) and the rest spread over 3 to 21. One seed gives the
    same route and reference at every difficulty; only the query changes.

    Parameters
    ----------
    n_frames : int, default=3000
        Frames per traverse.
    n_features : int, default=1024
        Descriptor length, at least 64 (two channels of 32 cells).
    difficulty : {"easy", "medium", "hard"}, default="medium"
        Severity of the query conditions.
    place_fraction : float, default=0.5
        Fraction of the channels that carry place structure, in (0, 1]; at least one
        channel does.
    mean_segment_length : float, default=200
        Mean length of a stretch, in frames, at least 30.
    tolerance : int, default=2
        Frames either side of the aligned reference that count as a correct match.
    random_state : int, RandomState instance or None, default=None
        Seed of the route, the reference and the query. The seed also draws which latent
        scenery process each feature shows, so two seeds give two routes seen through two
        different "feature extractors"; for a model that transfers, vary ``difficulty``
        (the query conditions) on one seed.

    Returns
    -------
    pair : TraversePair
        ``query``, ``reference`` (float32, ``(n_frames, n_features)``), ``ground_truth``
        and the latent truth: per-frame ``scenery_rate``, ``texture``,
        ``query_condition``, ``segment``, per-feature ``feature_kind``.

    Examples
    --------
    >>> from skvprseq.datasets import make_traverse_pair
    >>> pair = make_traverse_pair(500, 128, random_state=0)
    >>> pair.query.shape, pair.reference.dtype, pair.ground_truth.shape
    ((500, 128), dtype('float32'), (500, 500))
    >>> int(pair.place_features.sum()), pair.recommended_target_recall
    (64, 0.7)
    """
    n_frames, n_features, tolerance = int(n_frames), int(n_features), int(tolerance)
    place_fraction, mean_segment_length = float(place_fraction), float(mean_segment_length)
    _check_fits_in_memory(n_frames, n_features)
    setting = DIFFICULTIES[difficulty]

    route_seed, reference_seed, query_seed = _seed_sequence(random_state).spawn(3)
    route = _Route(
        np.random.default_rng(route_seed),
        n_frames,
        n_features,
        place_fraction,
        mean_segment_length,
    )
    reference = _traverse(
        route, np.random.default_rng(reference_seed), None, np.full(n_frames, REFERENCE_NOISE)
    )
    query_rng = np.random.default_rng(query_seed)
    condition = _smooth_processes(query_rng, n_frames, 1, CONDITION_LENGTH)[:, 0]
    condition = 1.0 / (1.0 + np.exp(-1.5 * condition))
    severity = CONDITION_RANGE[0] + (CONDITION_RANGE[1] - CONDITION_RANGE[0]) * condition
    query = _traverse(route, query_rng, setting.shift * severity, setting.noise * severity)
    return TraversePair(
        query=query,
        reference=reference,
        ground_truth=ground_truth_from_tolerance(n_frames, tolerance=tolerance),
        scenery_rate=route.rate,
        texture=route.texture,
        query_condition=condition,
        segment=route.segment.astype(np.int64),
        feature_kind=route.feature_kind,
        difficulty=difficulty,
        recommended_target_recall=setting.target_recall,
        tolerance=tolerance,
    )
