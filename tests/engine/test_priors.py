"""Position priors: windows from frame indices and from positions, and the thinning of a
traverse by distance, against plain loops over their definitions."""

import contextlib
import itertools
import math
import signal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skvprseq import aligned_windows, resample_by_distance, windows_from_positions


def oracle_position_windows(query_xy, reference_xy, radius):
    """The consecutive run of references within ``radius`` around the nearest one, or None."""
    windows = []
    for q in query_xy:
        distance = [math.dist(q, r) for r in reference_xy]
        inside = [j for j, d in enumerate(distance) if d <= radius]
        if not inside:
            windows.append(None)
            continue
        lo = hi = min(inside, key=lambda j: (distance[j], j))
        while lo > 0 and distance[lo - 1] <= radius:
            lo -= 1
        while hi + 1 < len(distance) and distance[hi + 1] <= radius:
            hi += 1
        windows.append((lo, hi + 1))
    return windows


def test_windows_from_positions_match_the_loops():
    rng = np.random.default_rng(18)
    # A route out along a curve and back: every place is passed twice.
    s = np.r_[np.linspace(0, 100, 150), np.linspace(100, 0, 150)]
    reference_xy = np.c_[s, 10 * np.sin(s / 15)] + rng.normal(scale=0.3, size=(300, 2))
    query_xy = reference_xy[::2] + rng.normal(scale=2.0, size=(150, 2))  # noisy GPS
    windows = windows_from_positions(query_xy, reference_xy, radius=8.0)
    assert windows.dtype == np.int64 and windows.shape == (150, 2)
    expected = oracle_position_windows(query_xy, reference_xy, 8.0)
    assert windows.tolist() == [list(w) for w in expected]
    # Each place was passed twice: the window is one pass, never both.
    assert np.all(windows[:, 1] - windows[:, 0] < 40)
    assert np.all(windows[:, 1] - windows[:, 0] >= 1)


def test_a_query_with_no_reference_in_range():
    reference_xy = np.c_[np.arange(20.0), np.zeros(20)]
    query_xy = np.array([[3.0, 0.5], [8.0, 50.0], [9.0, 60.0]])
    with pytest.raises(ValueError, match=r"within radius=2 of query frame 1 \(the nearest is 50"):
        windows_from_positions(query_xy, reference_xy, radius=2.0)
    windows = windows_from_positions(query_xy, reference_xy, radius=2.0, outside="nearest")
    # Frames 1 and 2 get the window of their nearest reference frames, 8 and 9.
    assert windows.tolist() == [[2, 5], [6, 11], [7, 12]]


def test_windows_from_positions_checks_its_arguments():
    xy = np.zeros((4, 2))
    radius = (
        r"The 'radius' parameter of windows_from_positions must be a finite float in the range "
        r"\(0\.0, inf\)\. Got {} instead"
    )
    with pytest.raises(ValueError, match=radius.format("0.0")):
        windows_from_positions(xy, xy, radius=0.0)
    with pytest.raises(ValueError, match=radius.format("inf")):
        windows_from_positions(xy, xy, radius=np.inf)
    with pytest.raises(ValueError, match="the same number of coordinates"):
        windows_from_positions(xy, np.zeros((4, 3)), radius=1.0)
    with pytest.raises(ValueError, match="query_xy must be finite"):
        windows_from_positions(np.full((2, 2), np.nan), xy, radius=1.0)
    with pytest.raises(
        ValueError,
        match=r"The 'outside' parameter of windows_from_positions must be a str among "
        r"\{('raise', 'nearest'|'nearest', 'raise')\}\. Got 'skip' instead",
    ):
        windows_from_positions(xy, xy, radius=1.0, outside="skip")


def test_aligned_windows_match_the_loops():
    for n_query, n_reference, size, scale in [(50, 50, 11, 1.0), (40, 100, 20, 2.5), (9, 9, 9, 1)]:
        expected = []
        for i in range(n_query):
            centre = min(math.floor(i * scale), n_reference - 1)
            start = min(max(centre - size // 2, 0), n_reference - size)
            expected.append([start, start + size])
        got = aligned_windows(n_query, n_reference, size=size, ref_scale=scale)
        assert got.tolist() == expected
    with pytest.raises(ValueError, match="size=12 is larger than the reference traverse"):
        aligned_windows(10, size=12)


def test_windows_from_positions_with_the_query_standing_at_its_nearest_frame():
    # outside="nearest": the loops' window of the nearest reference frame's own position.
    rng = np.random.default_rng(19)
    for _ in range(40):
        n_reference = int(rng.integers(1, 60))
        reference_xy = np.cumsum(
            rng.normal(size=(n_reference, 2)) * rng.choice([0.01, 1.0], size=(n_reference, 1)),
            axis=0,
        )
        if rng.random() < 0.3:
            reference_xy = np.round(reference_xy)  # repeated positions: ties
        query_xy = reference_xy[rng.integers(0, n_reference, size=20)] + rng.normal(size=(1, 2))
        radius = float(rng.choice([0.3, 1.0, 3.0, 50.0]))
        expected = []
        for q, window in zip(query_xy, oracle_position_windows(query_xy, reference_xy, radius)):
            if window is None:
                nearest = min(range(n_reference), key=lambda j: (math.dist(q, reference_xy[j]), j))
                (window,) = oracle_position_windows(reference_xy[[nearest]], reference_xy, radius)
            expected.append(list(window))
        got = windows_from_positions(query_xy, reference_xy, radius=radius, outside="nearest")
        assert got.tolist() == expected


def test_a_parked_robot_costs_its_length_not_its_square():
    # 6000 positions within millimetres (a robot parked with a noisy GPS), and 6000 identical
    # ones: every window is the whole stretch. The pairwise approach took 61 s and 3.3 GiB.
    rng = np.random.default_rng(20)
    for reference_xy in (rng.normal(scale=1e-3, size=(6000, 2)), np.zeros((6000, 2))):
        query_xy = reference_xy + rng.normal(scale=1e-3, size=(6000, 2))
        windows = windows_from_positions(query_xy, reference_xy, radius=1.0)
        assert windows.tolist() == [[0, 6000]] * 6000


def oracle_resampled(positions, spacing):
    """The first frame, then each frame whose distance along the path reaches the last kept
    frame's plus ``spacing``."""
    along = [0.0]
    for a, b in itertools.pairwise(positions):
        along.append(along[-1] + math.dist(a, b))
    kept = [0]
    for i in range(1, len(positions)):
        if along[i] >= along[kept[-1]] + spacing:
            kept.append(i)
    return kept


@settings(max_examples=60)
@given(
    steps=st.lists(st.floats(0, 3, allow_nan=False), min_size=0, max_size=80),
    spacing=st.sampled_from([0.1, 0.5, 1.0, 2.5]),
)
def test_resample_by_distance_matches_the_loop(steps, spacing):
    x = np.concatenate([[0.0], np.cumsum(steps)])
    positions = np.c_[x, 0.5 * x]
    kept = resample_by_distance(positions, spacing)
    assert kept.dtype == np.int64
    assert kept.tolist() == oracle_resampled(positions, spacing)


@contextlib.contextmanager
def returns_within(seconds):
    """Fail, rather than hang, when the block does not finish within ``seconds``."""

    def stop(signum, frame):
        raise AssertionError(f"did not return within {seconds} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def test_resample_by_distance_refuses_a_spacing_below_the_path_resolution():
    # 20,000 unit steps: past 2**12 along the path, floats are further apart than 1e-12, so
    # "the first frame 1e-12 further on" is the frame itself there.
    positions = np.c_[np.arange(20_000.0), np.zeros(20_000)]
    with returns_within(10), pytest.raises(ValueError) as error:
        resample_by_distance(positions, 1e-12)
    message = str(error.value)
    assert "spacing=1e-12 is below the resolution of the path length" in message
    assert "along the 20,000 frames, 19999 long" in message
    # The smallest spacing the rule takes at that length keeps every frame.
    smallest = float(np.spacing(19_999.0))
    assert resample_by_distance(positions, smallest).tolist() == list(range(20_000))
    with returns_within(10), pytest.raises(ValueError, match="below the resolution"):
        resample_by_distance(positions, smallest / 2)


def test_resample_by_distance_of_huge_and_tiny_coordinates():
    # Squares of 1e200 overflow: the path length is measured in a rescaled unit (by a power
    # of two, exactly), so that the frames kept are those of the same path at any scale.
    steps = np.random.default_rng(3).integers(0, 4, size=300).astype(float)
    x = np.concatenate([[0.0], np.cumsum(steps)])
    positions = np.c_[x, 0.5 * x]
    expected = oracle_resampled(positions, 2.5)
    for scale in (2.0**670, 1e200, 2.0**-1000, 1e-300):
        with returns_within(10):
            kept = resample_by_distance(positions * scale, 2.5 * scale)
        assert kept.tolist() == expected, scale
    # The scaled coordinates' own spacing is still refused below their resolution.
    with returns_within(10), pytest.raises(ValueError, match="below the resolution"):
        resample_by_distance(positions * 1e200, 1.0)
    # Coordinates near the largest float: their differences would overflow.
    edge = np.array([[-1.5e308, 0.0], [1.5e308, 0.0], [1.5e308, 1e308]])
    with returns_within(10):
        assert resample_by_distance(edge, 1e308).tolist() == [0, 1, 2]
    # Tiny coordinates, a huge spacing: the first frame only.
    assert resample_by_distance(positions * 1e-300, 1e300).tolist() == [0]


def test_resample_by_distance_checks_its_arguments():
    with pytest.raises(
        ValueError,
        match=r"The 'spacing' parameter of resample_by_distance must be a finite float in the "
        r"range \(0\.0, inf\)\. Got 0\.0 instead",
    ):
        resample_by_distance(np.zeros((3, 2)), 0.0)
    with pytest.raises(ValueError, match="positions must be finite"):
        resample_by_distance(np.array([[0.0, 0.0], [np.nan, 1.0]]), 1.0)
    with pytest.raises(ValueError, match="positions must hold at least one position"):
        resample_by_distance(np.zeros((0, 2)), 1.0)
    with pytest.raises(ValueError, match="positions must be a 2-D array"):
        resample_by_distance(np.zeros(3), 1.0)
