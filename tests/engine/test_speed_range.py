"""The sweep over a speed range (Definitions: def-speed-range) against the plain loop."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skvprseq import Chunks, as_ground_truth, make_chunks, sequence_sweep
from skvprseq.engine._speed_range import (
    SpeedRangePlan,
    speed_range_scores,
    speed_range_velocities,
)

LENGTHS = [1, 2, 3, 5, 8, 11]


def scaled_route(n_query, ref_scale, *, size=10, step=3, seed=4, noise=0.5):
    """A reference recorded ``ref_scale`` times as often as the query (whose speed swings),
    windows covering both traverse ends, and ground truth within a frame of each place."""
    rng = np.random.default_rng(seed)
    speed = ref_scale * (1.0 + 0.5 * np.sin(np.arange(n_query) / 6.0))
    place = np.concatenate([[0.0], np.cumsum(speed[:-1])])
    n_reference = int(np.ceil(place[-1])) + size * int(np.ceil(ref_scale)) + 4
    route = np.cumsum(rng.normal(size=(n_reference, 5)), axis=0)
    reference = (np.logaddexp(route, 0) + 0.1).astype(np.float32)
    near = np.round(place).astype(int)
    query = reference[near] + noise * rng.normal(size=(n_query, 5))
    chunks = make_chunks(
        n_query, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale
    )
    pairs = np.c_[np.repeat(np.arange(n_query), 3), (near[:, None] + [-1, 0, 1]).ravel()]
    pairs = pairs[(pairs[:, 1] >= 0) & (pairs[:, 1] < n_reference)]
    return query.astype(np.float32), reference, chunks, as_ground_truth(pairs, n_query, n_reference)


def test_velocities_of_a_length():
    assert speed_range_velocities(1, (0.6, 1.6)).tolist() == [1.0]
    assert speed_range_velocities(3, (0.6, 1.6)).tolist() == [1.0, 1.5]
    # 0.6 x 20 and 1.6 x 20 are integers: both ends count.
    assert speed_range_velocities(21, (0.6, 1.6)).tolist() == [e / 20 for e in range(12, 33)]
    # 0.7 x 10 is 7.000000000000001 in floating point: still 7.
    assert speed_range_velocities(11, (0.7, 0.9)).tolist() == [0.7, 0.8, 0.9]
    assert speed_range_velocities(4, (0.5, 0.6)).size == 0


@pytest.mark.parametrize("ref_scale", [1.0, 2.0])
@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_descriptors_match_the_plain_loop(oracle, alignment, ref_scale):
    query, reference, chunks, truth = scaled_route(60, ref_scale)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=LENGTHS,
        alignment=alignment,
        speed_range=(0.6, 1.6),
        block_size=3,
        per_query=True,
    )
    similarity = oracle.cosine(query, reference)
    correct, confidence = oracle.speed_range_per_query(
        similarity, truth, chunks, LENGTHS, alignment, (0.6, 1.6)
    )
    # The windows reach both traverse ends.
    assert chunks.query_start[0] == 0 and chunks.reference_start[0] == 0
    np.testing.assert_array_equal(sweep.correct, correct)
    finite = np.isfinite(confidence)
    np.testing.assert_array_equal(np.isfinite(sweep.confidence), finite)
    np.testing.assert_allclose(sweep.confidence[finite], confidence[finite], rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(sweep.recall, correct.mean(axis=1))
    assert sweep.speed_range == (0.6, 1.6)
    assert "speed_range=(0.6, 1.6)" in repr(sweep)
    np.testing.assert_array_equal(
        sweep.velocities,
        np.unique(np.concatenate([speed_range_velocities(L, (0.6, 1.6)) for L in LENGTHS])),
    )


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_a_global_window_matches_the_plain_loop(oracle, alignment):
    # One window holding the whole reference: the band in reference-frame coordinates, with
    # trajectories leaving the reference at both ends.
    query, reference, _, truth = scaled_route(30, 1.0)
    chunks = Chunks(np.array([0, 10]), np.array([0, 0]), 20, len(reference), 30, len(reference))
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=LENGTHS,
        alignment=alignment,
        speed_range=(0.5, 2.0),
        per_query=True,
    )
    similarity = oracle.cosine(query, reference)
    correct, _ = oracle.speed_range_per_query(
        similarity, truth, chunks, LENGTHS, alignment, (0.5, 2.0)
    )
    np.testing.assert_array_equal(sweep.correct, correct)


@settings(max_examples=40, deadline=None)
@given(
    n_query=st.integers(6, 30),
    extra_reference=st.integers(0, 12),
    size=st.integers(1, 8),
    step=st.integers(1, 5),
    lengths=st.lists(st.integers(1, 12), min_size=1, max_size=4, unique=True).map(sorted),
    alignment=st.sampled_from(["centered", "trailing"]),
    ref_scale=st.sampled_from([1.0, 2.0, 1.5, 0.75]),
    speed_range=st.sampled_from([(0.6, 1.6), (0.5, 1.0), (0.9, 1.1), (1.0, 3.0)]),
    seed=st.integers(0, 2**31 - 1),
)
def test_precomputed_ties_and_ends_match_the_plain_loop(
    oracle, n_query, extra_reference, size, step, lengths, alignment, ref_scale, speed_range, seed
):
    # Small integer similarities: sums are exact in any order, ties are frequent, and the
    # smallest candidate must win them.
    rng = np.random.default_rng(seed)
    size = min(size, n_query)
    n_reference = max(n_query + extra_reference, int(np.ceil(n_query * ref_scale)) + 1)
    try:
        chunks = make_chunks(
            n_query, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale
        )
    except ValueError:
        return  # the windows do not fit: make_chunks says so, tested elsewhere
    similarity = rng.integers(0, 4, size=(n_query, n_reference)).astype(np.float64)
    truth = as_ground_truth(rng.random((n_query, n_reference)) < 0.3, n_query, n_reference)
    sweep = sequence_sweep(
        None,
        None,
        truth,
        chunks,
        similarity=similarity,
        lengths=lengths,
        alignment=alignment,
        speed_range=speed_range,
        per_query=True,
        block_size=int(rng.integers(1, 4)),
    )
    correct, confidence = oracle.speed_range_per_query(
        similarity, truth, chunks, lengths, alignment, speed_range
    )
    np.testing.assert_array_equal(sweep.correct, correct)
    finite = np.isfinite(confidence)
    np.testing.assert_allclose(sweep.confidence[finite], confidence[finite], atol=1e-6)


@pytest.mark.parametrize("skew", [0, 1])
@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_kernel_drops_the_terms_outside_the_traverses(oracle, alignment, skew):
    rng = np.random.default_rng(7)
    n_query, n_reference, d0, width = 25, 30, -3, 28
    similarity = rng.integers(0, 5, size=(n_query, n_reference)).astype(np.float32)
    lengths = [1, 2, 4, 7]
    plan = SpeedRangePlan.build(lengths, alignment, (0.6, 1.6), 1.5)
    left, right = plan.reach(skew)
    band = np.zeros((n_query, left + width + right), dtype=np.float32)
    for q in range(n_query):
        for u in range(band.shape[1]):
            j = skew * q + d0 - left + u
            if 0 <= j < n_reference:
                band[q, u] = similarity[q, j]
    scores = speed_range_scores(
        band, 0, n_query, plan, (left, right), skew, (0, d0, n_query, n_reference)
    )
    for index, length in enumerate(lengths):
        slopes = [1.5 * v for v in oracle.speed_range_velocities(length, 0.6, 1.6)]
        for q in range(n_query):
            for t in range(width):
                j = skew * q + d0 + t
                if 0 <= j < n_reference:
                    expected = max(
                        oracle.trajectory_score(similarity, q, j, length, alignment, s)
                        for s in slopes
                    )
                    assert scores[index, q, t] == np.float32(expected), (length, q, j)


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"speed_range": (1.6, 0.6)}, ValueError, "speed_range must have lo < hi"),
        ({"speed_range": (1.0, 1.0)}, ValueError, "speed_range must have lo < hi"),
        ({"speed_range": (0.0, 1.6)}, ValueError, "speed_range must have lo > 0"),
        ({"speed_range": (-1.0, 1.6)}, ValueError, "speed_range must have lo > 0"),
        ({"speed_range": (0.6, np.inf)}, ValueError, "speed_range must be finite"),
        ({"speed_range": (np.nan, 1.6)}, ValueError, "speed_range must be finite"),
        ({"speed_range": (0.6, 1.0, 1.6)}, TypeError, "speed_range must be a pair"),
        ({"speed_range": ("a", "b")}, TypeError, "speed_range must be a pair"),
        ({"speed_range": (1.2, 1.4)}, ValueError, "holds no velocity e / \\(L - 1\\) at length 3"),
        (
            {"speed_range": (0.6, 1.6), "velocities": (1.0,)},
            ValueError,
            "give velocities or speed_range, not both",
        ),
        (
            {"speed_range": (0.6, 1.6), "candidates": 3},
            ValueError,
            "speed_range does not combine with candidates or client",
        ),
    ],
)
def test_bad_speed_range(options, error, match):
    query, reference, chunks, truth = scaled_route(30, 1.0)
    with pytest.raises(error, match=match):
        sequence_sweep(query, reference, truth, chunks, lengths=[1, 3], **options)


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_contrast_enhancement_then_a_speed_range(oracle, alignment):
    query, reference, chunks, truth = scaled_route(45, 1.0, seed=9)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=[1, 4, 9],
        alignment=alignment,
        speed_range=(0.6, 1.6),
        enhance=3,
        per_query=True,
        n_jobs=2,
    )
    enhanced = oracle.contrast_enhanced(oracle.cosine(query, reference), 3)
    correct, _ = oracle.speed_range_per_query(
        enhanced, truth, chunks, [1, 4, 9], alignment, (0.6, 1.6)
    )
    np.testing.assert_array_equal(sweep.correct, correct)


def test_tiles_of_rows_match_the_plain_loop(oracle, monkeypatch):
    # The band's rows are scored in tiles whose shape sums fit a budget: with tiles of 8 rows
    # (the smallest), every score is still the plain loop's.
    import skvprseq.engine._speed_range as kernel

    rng = np.random.default_rng(5)
    lengths = [1, 3, 6, 11]
    plan = SpeedRangePlan.build(lengths, "trailing", (0.6, 1.6), 1.0)
    left, right = plan.reach(1)
    n_query, n_reference, width = 75, 120, 30
    band = rng.integers(0, 5, size=(n_query, left + width + right)).astype(np.float32)
    similarity = np.zeros((n_query, n_reference))
    for q in range(n_query):
        for u in range(band.shape[1]):
            j = q - left + u  # diagonal coordinates, the candidates' first reference d0 = 0
            if 0 <= j < n_reference:
                similarity[q, j] = band[q, u]
            else:
                band[q, u] = 0
    monkeypatch.setattr(kernel, "TILE_BYTES", 1)
    assert kernel._tile_rows(plan.graph(1), n_query, width) == 8
    scores = speed_range_scores(
        band, 0, n_query, plan, (left, right), 1, (0, 0, n_query, n_reference)
    )
    for index, length in enumerate(lengths):
        velocities = oracle.speed_range_velocities(length, 0.6, 1.6)
        for q in range(n_query):
            for t in range(width):
                expected = max(
                    oracle.trajectory_score(similarity, q, q + t, length, "trailing", v)
                    for v in velocities
                )
                assert scores[index, q, t] == np.float32(expected), (length, q, t)
