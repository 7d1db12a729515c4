import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from skvprseq import Chunks, chunks_from_ground_truth, chunks_from_positions, make_chunks
from skvprseq.engine._chunks import largest_size


@given(
    n_query=st.integers(1, 400),
    size=st.integers(1, 100),
    step=st.integers(1, 40),
    ref_scale=st.sampled_from([0.5, 1.0, 1.3, 2.0, 0.77]),
)
def test_windows_follow_the_definition(n_query, size, step, ref_scale):
    if size > n_query:
        with pytest.raises(ValueError, match="larger than the query traverse"):
            make_chunks(n_query, size=size, step=step)
        return
    reference_size = round(size * ref_scale)
    starts = []
    s = 0
    while s + size <= n_query:
        starts.append(s)
        s += step
    n_reference = math.floor(starts[-1] * ref_scale) + reference_size
    if reference_size < 1:
        return
    chunks = make_chunks(
        n_query, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale
    )
    assert len(chunks) == len(starts)
    assert chunks.query_start.tolist() == starts
    assert chunks.reference_start.tolist() == [math.floor(s * ref_scale) for s in starts]
    assert (chunks.query_size, chunks.reference_size) == (size, reference_size)
    assert (chunks.n_query, chunks.n_reference) == (n_query, n_reference)


def test_paper_chunk_counts():
    # Table I of the paper (step 5): Nordland 11923 frames -> 2370 chunks.
    assert len(make_chunks(11923, size=75, step=5)) == 2370


def test_reference_windows_are_read_only_views():
    reference = np.arange(200 * 3, dtype=np.float32).reshape(200, 3)
    chunks = make_chunks(200, size=20, step=7)
    windows = chunks.reference_windows(reference)
    assert windows.shape == (len(chunks), 20, 3)
    assert np.shares_memory(windows, reference)
    assert not windows.flags.writeable
    for c, start in enumerate(chunks.query_start):
        np.testing.assert_array_equal(windows[c], reference[start : start + 20])
    with pytest.raises(ValueError, match="read-only"):
        windows[0, 0, 0] = 1


def test_reference_windows_with_uneven_starts_are_a_tuple_of_views():
    reference = np.random.default_rng(0).random((130, 4))
    chunks = make_chunks(100, size=10, step=3, n_reference=130, ref_scale=1.3)
    assert chunks.reference_step is None
    windows = chunks.reference_windows(reference)
    assert isinstance(windows, tuple) and len(windows) == len(chunks)
    for window, start in zip(windows, chunks.reference_start):
        assert window.shape == (13, 4) and not window.flags.writeable
        assert np.shares_memory(window, reference)
        np.testing.assert_array_equal(window, reference[start : start + 13])


def test_reference_windows_from_a_memory_map(tmp_path):
    path = tmp_path / "reference.npy"
    np.save(path, np.random.default_rng(1).random((500, 16)).astype(np.float32))
    reference = np.load(path, mmap_mode="r")
    windows = make_chunks(500, size=75, step=5).reference_windows(reference)
    assert windows.shape == (86, 75, 16)
    assert np.shares_memory(windows, reference)
    np.testing.assert_array_equal(windows[-1], reference[425:500])


def test_indexing_returns_chunks():
    chunks = make_chunks(100, size=10, step=10)
    subset = chunks[np.array([7, 2, 2])]
    assert isinstance(subset, Chunks)
    assert subset.query_start.tolist() == [70, 20, 20]
    assert chunks[2:4].query_start.tolist() == [20, 30]
    assert chunks[chunks.query_start >= 80].query_start.tolist() == [80, 90]
    assert len(chunks[np.array([], dtype=int)]) == 0
    with pytest.raises(IndexError, match="out of range"):
        chunks[np.array([10])]
    with pytest.raises(IndexError, match="boolean chunk mask"):
        chunks[np.array([True, False])]
    with pytest.raises(IndexError, match="integer array"):
        chunks[np.array([0.5])]


def test_starts_cannot_be_changed():
    chunks = make_chunks(50, size=10, step=5)
    for starts in (chunks.query_start, chunks.reference_start):
        with pytest.raises(ValueError, match="read-only"):
            starts[0] = 3
    with pytest.raises(AttributeError):
        chunks.query_start = np.arange(9)
    # Built from the caller's arrays, the chunks keep copies of them.
    starts = np.arange(0, 40, 10)
    copied = Chunks(starts, starts, 10, 10, 50, 50)
    starts[0] = 5
    assert copied.query_start[0] == copied.reference_start[0] == 0
    assert not copied.reference_start.flags.writeable


# scikit-learn's InvalidParameterError messages, for make_chunks's parameters.
INT_AT_LEAST_1 = r"The '{}' parameter of make_chunks must be an int in the range \[1, inf\)\."
POSITIVE_REAL = (
    r"The '{}' parameter of make_chunks must be a finite float in the range \(0\.0, inf\)\."
)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (dict(n_query=10, size=11), ValueError, "size=11 is larger than the query traverse"),
        (dict(n_query=10, size=0), ValueError, INT_AT_LEAST_1.format("size")),
        (dict(n_query=10, step=0, size=5), ValueError, INT_AT_LEAST_1.format("step")),
        (dict(n_query=10, size=5, step=2.5), TypeError, INT_AT_LEAST_1.format("step")),
        (dict(n_query=10, size=5, ref_scale=0), ValueError, POSITIVE_REAL.format("ref_scale")),
        (dict(n_query=10, size=5, ref_scale=np.nan), ValueError, POSITIVE_REAL.format("ref_scale")),
        (dict(n_query=10, size=5, n_reference=8), ValueError, "outside the reference traverse"),
        (dict(n_query=10, size=5, ref_scale=0.05), ValueError, "at least one reference frame"),
        (dict(n_query="10"), TypeError, INT_AT_LEAST_1.format("n_query")),
        (dict(n_query=True), TypeError, INT_AT_LEAST_1.format("n_query")),
        (dict(n_query=10, size=5, ref_scale=np.inf), ValueError, POSITIVE_REAL.format("ref_scale")),
    ],
)
def test_bad_parameters(kwargs, error, message):
    with pytest.raises(error, match=message):
        make_chunks(**kwargs)


def test_reference_windows_bad_input():
    chunks = make_chunks(20, size=5)
    with pytest.raises(ValueError, match="reference has 19 frames"):
        chunks.reference_windows(np.zeros((19, 2)))
    with pytest.raises(ValueError, match="2-D array"):
        chunks.reference_windows(np.zeros(20))
    with pytest.raises(TypeError, match="real numbers"):
        chunks.reference_windows(np.zeros((20, 2), dtype=complex))


# Chunks built by hand are checked at construction, not deep inside the sweep, by the same
# validator and in the same words as make_chunks' parameters.
CHUNKS_COUNT = (
    r"The '{}' parameter of Chunks must be an int in the range \[1, inf\)\. Got {} instead\."
)


@pytest.mark.parametrize(
    "arguments, error, message",
    [
        (([0], [0], 0, 1, 5, 5), ValueError, CHUNKS_COUNT.format("query_size", 0)),
        (([0], [0], 1, 0, 5, 5), ValueError, CHUNKS_COUNT.format("reference_size", 0)),
        (([0], [0], 1, 1, 0, 5), ValueError, CHUNKS_COUNT.format("n_query", 0)),
        (([0], [0], True, 1, 5, 5), TypeError, CHUNKS_COUNT.format("query_size", True)),
        (([0], [0], 1.0, 1, 5, 5), TypeError, CHUNKS_COUNT.format("query_size", r"1\.0")),
        (([0.5], [0], 1, 1, 5, 5), TypeError, "query_start must be a 1-D array of integer"),
        (([[0]], [0], 1, 1, 5, 5), TypeError, "query_start must be a 1-D array"),
        (([4], [0], 2, 1, 5, 5), ValueError, "query_start must place every window inside"),
        (([0], [-1], 1, 1, 5, 5), ValueError, "reference_start must place every window"),
        (([0, 1], [0], 1, 1, 5, 5), ValueError, "one entry per chunk, got 2 and 1"),
    ],
)
def test_chunks_are_checked_at_construction(arguments, error, message):
    query_start, reference_start, *sizes = arguments
    with pytest.raises(error, match=message):
        Chunks(np.array(query_start), np.array(reference_start), *sizes)


def oracle_centered_chunks(centre_of, n_query, n_reference, size, step, reference_size):
    """Query windows every ``step``; each reference window centered on ``centre_of(s)`` (None
    where a window has no centre: then interpolated from its neighbours), clipped inside."""
    starts = list(range(0, n_query - size + 1, step))
    centres = [centre_of(s) for s in starts]
    known = [c for c, centre in enumerate(centres) if centre is not None]
    filled = []
    for c, centre in enumerate(centres):
        if centre is not None:
            filled.append(centre)
        elif c < known[0]:
            filled.append(centres[known[0]])
        elif c > known[-1]:
            filled.append(centres[known[-1]])
        else:
            left = max(k for k in known if k < c)
            right = min(k for k in known if k > c)
            value = centres[left] + (centres[right] - centres[left]) * (c - left) / (right - left)
            filled.append(math.floor(value))
    starts_ref = [
        min(max(c - reference_size // 2, 0), n_reference - reference_size) for c in filled
    ]
    return starts, starts_ref


def floor_median(values):
    ordered = sorted(values)
    middle = len(ordered) // 2
    if len(ordered) % 2:
        return ordered[middle]
    return math.floor((ordered[middle - 1] + ordered[middle]) / 2)


@given(
    n_query=st.integers(1, 60),
    n_reference=st.integers(1, 60),
    size=st.integers(1, 20),
    step=st.integers(1, 9),
    reference_size=st.one_of(st.none(), st.integers(1, 20)),
    density=st.sampled_from([0.01, 0.05, 0.3]),
    seed=st.integers(0, 2**31 - 1),
)
def test_chunks_from_ground_truth_follow_the_definition(
    n_query, n_reference, size, step, reference_size, density, seed
):
    matrix = np.random.default_rng(seed).random((n_query, n_reference)) < density
    expected_size = size if reference_size is None else reference_size
    if size > n_query or expected_size > n_reference or not matrix.any():
        with pytest.raises(ValueError):
            chunks_from_ground_truth(matrix, size=size, step=step, reference_size=reference_size)
        return

    def centre_of(s):
        references = [j for i in range(s, s + size) for j in np.flatnonzero(matrix[i])]
        return floor_median(references) if references else None

    starts = range(0, n_query - size + 1, step)
    if all(centre_of(s) is None for s in starts):
        with pytest.raises(ValueError, match="no window of"):
            chunks_from_ground_truth(matrix, size=size, step=step, reference_size=reference_size)
        return
    chunks = chunks_from_ground_truth(
        matrix, size=size, step=step, reference_size=reference_size, ref_scale=1.5
    )
    query_start, reference_start = oracle_centered_chunks(
        centre_of, n_query, n_reference, size, step, expected_size
    )
    assert chunks.query_start.tolist() == query_start
    assert chunks.reference_start.tolist() == reference_start
    assert (chunks.query_size, chunks.reference_size) == (size, expected_size)
    assert chunks.ref_scale == 1.5 and chunks[[0]].ref_scale == 1.5


def test_chunks_from_ground_truth_follow_a_drifting_real_route():
    # Two traverses whose offset drifts from 10 to 80 frames: linear windows lose the route,
    # windows from the ground truth hold it.
    n_query = 600
    offset = np.round(10 + 70 * np.arange(n_query) / n_query).astype(int)
    matrix = np.zeros((n_query, 700), dtype=bool)
    place = np.arange(n_query) + offset
    for d in (-1, 0, 1):
        matrix[np.arange(n_query), place + d] = True
    chunks = chunks_from_ground_truth(matrix, size=50, step=10)
    centres = chunks.reference_start + 25
    truth_centres = place[chunks.query_start + 25]
    assert np.all(np.abs(centres - truth_centres) <= 2)


@given(
    n_query=st.integers(1, 50),
    n_reference=st.integers(1, 50),
    size=st.integers(1, 15),
    step=st.integers(1, 9),
    reference_size=st.one_of(st.none(), st.integers(1, 15)),
    seed=st.integers(0, 2**31 - 1),
)
def test_chunks_from_positions_follow_the_definition(
    n_query, n_reference, size, step, reference_size, seed
):
    rng = np.random.default_rng(seed)
    reference_xy = np.round(np.cumsum(rng.normal(size=(n_reference, 2)), axis=0))  # ties
    query_xy = reference_xy[rng.integers(0, n_reference, size=n_query)] + rng.normal(
        size=(n_query, 2)
    )
    expected_size = size if reference_size is None else reference_size
    if size > n_query or expected_size > n_reference:
        with pytest.raises(ValueError):
            chunks_from_positions(
                query_xy, reference_xy, size=size, step=step, reference_size=reference_size
            )
        return
    nearest = [
        min(range(n_reference), key=lambda j: (math.dist(q, reference_xy[j]), j)) for q in query_xy
    ]
    chunks = chunks_from_positions(
        query_xy, reference_xy, size=size, step=step, reference_size=reference_size
    )
    query_start, reference_start = oracle_centered_chunks(
        lambda s: floor_median(nearest[s : s + size]),
        n_query,
        n_reference,
        size,
        step,
        expected_size,
    )
    assert chunks.query_start.tolist() == query_start
    assert chunks.reference_start.tolist() == reference_start


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (
            lambda: chunks_from_ground_truth(np.zeros((5, 5), bool), size=2),
            ValueError,
            "no correct",
        ),
        (lambda: chunks_from_ground_truth([[1, 2]], size=1), TypeError, "boolean matrix"),
        (lambda: chunks_from_ground_truth(np.eye(5, dtype=bool), size=6), ValueError, "larger"),
        (
            lambda: chunks_from_ground_truth(np.eye(5, dtype=bool), size=2, reference_size=6),
            ValueError,
            "reference_size=6 is larger",
        ),
        (
            lambda: chunks_from_ground_truth(np.eye(5, dtype=bool), size=2, ref_scale=0),
            ValueError,
            r"The 'ref_scale' parameter of chunks_from_ground_truth must be a finite float in the "
            r"range \(0\.0, inf\)\. Got 0 instead\.",
        ),
        (
            lambda: chunks_from_positions(np.zeros((4, 2)), np.zeros((4, 3)), size=2),
            ValueError,
            "same number of coordinates",
        ),
        (
            lambda: chunks_from_positions(np.zeros((4, 2)), np.zeros((4, 2)), size=2, step=0),
            ValueError,
            r"The 'step' parameter of chunks_from_positions must be an int in the range \[1, inf\)",
        ),
    ],
)
def test_windows_where_the_route_is_check_their_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_ground_truth_without_a_correct_pair_gives_no_route_to_centre_on():
    with pytest.raises(ValueError, match="ground_truth holds no correct pair"):
        chunks_from_ground_truth(np.zeros((40, 40), dtype=bool), size=10, step=5)


def largest_fitting_size(n_query, n_reference, ref_scale):
    """The largest window of query frames whose reference window fits, one size at a time."""
    fitting = [
        size
        for size in range(1, n_query + 1)
        if size * ref_scale <= n_reference + 0.5 and round(size * ref_scale) <= n_reference
    ]
    return max(fitting, default=0)


@given(
    n_query=st.integers(1, 300),
    n_reference=st.integers(1, 300),
    ref_scale=st.floats(0.01, 400.0),
)
def test_largest_size_is_a_loop_over_the_sizes(n_query, n_reference, ref_scale):
    expected = largest_fitting_size(n_query, n_reference, ref_scale)
    assert largest_size(n_query, n_reference, ref_scale) == expected
    if expected and round(expected * ref_scale) >= 1:
        # The size it names is one make_chunks takes (one window: later ones start further
        # along the reference, which is the traverse's length, not the window's).
        chunks = make_chunks(
            n_query, size=expected, step=n_query, n_reference=n_reference, ref_scale=ref_scale
        )
        assert chunks.reference_size <= n_reference


@pytest.mark.parametrize(
    "size, n_reference, ref_scale, fix",
    [
        # The window is too long for the reference at this scale: the fix is the size.
        (100, 60, 1.0, "pass a smaller size, at most 60 at this ref_scale"),
        (100, 300, 4.0, "pass a smaller size, at most 75 at this ref_scale"),
        # 41 * 1.5 = 61.5 is within half a frame of 61 but rounds to 62 frames.
        (41, 61, 1.5, "pass a smaller size, at most 40 at this ref_scale"),
        # Not even one query frame's window fits: then the scale is what is wrong.
        (5, 60, 100.0, "not even one query frame's window fits: pass a smaller ref_scale"),
    ],
)
def test_a_window_too_long_for_the_reference_names_the_fix(size, n_reference, ref_scale, fix):
    with pytest.raises(ValueError, match="more than the reference traverse") as error:
        make_chunks(1000, size=size, n_reference=n_reference, ref_scale=ref_scale)
    assert str(error.value).endswith(fix)
