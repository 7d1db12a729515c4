import time

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import spearmanr

from skvprseq import make_chunks, sequence_sweep
from skvprseq.datasets import TraversePair, make_traverse_pair


@pytest.fixture(scope="module")
def pair():
    return make_traverse_pair(3000, 256, random_state=3)


def test_shapes_dtypes_and_latent_truth(pair):
    n, f = 3000, 256
    assert isinstance(pair, TraversePair)
    for array in (pair.query, pair.reference):
        assert array.shape == (n, f)
        assert array.dtype == np.float32
        assert array.min() >= 0
        assert np.isfinite(array).all()
        # ReLU'ed: a good part of the features is exactly zero, as in CNN feature maps.
        assert 0.05 < (array == 0).mean() < 0.8
    for latent in (pair.scenery_rate, pair.texture, pair.query_condition, pair.segment):
        assert latent.shape == (n,)
    assert np.all((pair.texture > 0) & (pair.texture <= 1))
    assert np.all((pair.query_condition > 0) & (pair.query_condition < 1))
    assert np.all(1 / pair.scenery_rate >= 8 * np.exp(-1.5))
    assert pair.feature_kind.shape == (f,)
    assert set(pair.feature_kind) == {"place", "dynamic", "misleading"}
    # 256 features = 8 channels of 32 cells; half of the channels carry place structure.
    assert pair.place_features.sum() == 4 * 32
    assert pair.recommended_target_recall == 0.7
    assert "TraversePair(n_frames=3000" in repr(pair)


def test_feature_kinds_come_in_whole_channels():
    pair = make_traverse_pair(100, 200, place_fraction=0.25, random_state=0)
    channels = pair.feature_kind.reshape(-1)[: 6 * 32].reshape(6, 32)
    assert all(len(set(row)) == 1 for row in channels)
    assert (pair.feature_kind[192:] == pair.feature_kind[192]).all()
    # ceil(200 / 32) = 7 channels, round(0.25 * 7) = 2 of them place channels.
    kinds = [pair.feature_kind[32 * c] for c in range(7)]
    assert kinds.count("place") == 2


def test_segments_are_contiguous_and_long_enough(pair):
    segment = pair.segment
    assert segment[0] == 0
    assert set(np.diff(segment)) <= {0, 1}
    lengths = np.bincount(segment)
    assert lengths.min() >= 30
    # The mean length of the default is 200 frames.
    assert 100 < lengths.mean() < 400


def test_ground_truth_is_the_tolerance_band(oracle):
    pair = make_traverse_pair(40, 64, tolerance=3, random_state=1)
    gt = pair.ground_truth
    assert isinstance(gt, sp.csr_array)
    assert gt.dtype == bool
    np.testing.assert_array_equal(gt.toarray(), oracle.tolerance_band(40, 40, 3))


def test_same_seed_same_pair_and_different_seeds_differ():
    a = make_traverse_pair(300, 64, random_state=7)
    b = make_traverse_pair(300, 64, random_state=7)
    c = make_traverse_pair(300, 64, random_state=8)
    np.testing.assert_array_equal(a.query, b.query)
    np.testing.assert_array_equal(a.reference, b.reference)
    np.testing.assert_array_equal(a.segment, b.segment)
    assert not np.array_equal(a.reference, c.reference)
    assert not np.array_equal(a.query, c.query)


def test_random_state_instance_is_used_and_advanced():
    rng = np.random.RandomState(0)
    first = make_traverse_pair(100, 64, random_state=rng)
    second = make_traverse_pair(100, 64, random_state=rng)
    again = make_traverse_pair(100, 64, random_state=np.random.RandomState(0))
    assert not np.array_equal(first.reference, second.reference)
    np.testing.assert_array_equal(first.reference, again.reference)


def test_difficulty_changes_only_the_query():
    easy = make_traverse_pair(600, 64, difficulty="easy", random_state=5)
    hard = make_traverse_pair(600, 64, difficulty="hard", random_state=5)
    np.testing.assert_array_equal(easy.reference, hard.reference)
    np.testing.assert_array_equal(easy.query_condition, hard.query_condition)
    assert not np.array_equal(easy.query, hard.query)
    assert (easy.recommended_target_recall, hard.recommended_target_recall) == (0.8, 0.6)

    def discrepancy(p):
        place = p.place_features
        return np.abs(np.log1p(p.query[:, place]) - np.log1p(p.reference[:, place])).mean()

    assert discrepancy(hard) > 1.3 * discrepancy(easy)


def _spearman(a, b):
    return spearmanr(a, b)[0]


def _window_means(values, chunks):
    return np.array([values[s : s + chunks.query_size].mean() for s in chunks.query_start])


def test_reference_variation_follows_the_scenery_in_place_features_only(pair):
    chunks = make_chunks(3000)
    variation = np.asarray(chunks.reference_windows(pair.reference)).std(axis=1, ddof=1)
    richness = _window_means(pair.scenery_rate * pair.texture, chunks)
    place = pair.place_features
    assert _spearman(variation[:, place].mean(axis=1), richness) > 0.8
    per_feature = [_spearman(variation[:, j], richness) for j in np.flatnonzero(place)]
    assert np.median(per_feature) > 0.6
    dynamic = [
        _spearman(variation[:, j], richness) for j in np.flatnonzero(pair.feature_kind == "dynamic")
    ]
    assert np.median(np.abs(dynamic)) < 0.2


def test_misleading_clutter_is_unrelated_to_the_scenery_on_a_long_route():
    # On a short route a handful of busy or quiet stretches can line up with the scenery by
    # chance (that is what misleads); on a long one the correlation vanishes.
    pair = make_traverse_pair(12000, 128, place_fraction=0.25, random_state=0)
    chunks = make_chunks(12000)
    variation = np.asarray(chunks.reference_windows(pair.reference)).std(axis=1, ddof=1)
    richness = _window_means(pair.scenery_rate * pair.texture, chunks)
    misleading = np.flatnonzero(pair.feature_kind == "misleading")
    assert len(misleading) == 32
    rho = [_spearman(variation[:, j], richness) for j in misleading if variation[:, j].std() > 0]
    assert np.median(np.abs(rho)) < 0.25


def test_misleading_clutter_varies_along_the_route(pair):
    chunks = make_chunks(3000)
    variation = np.asarray(chunks.reference_windows(pair.reference)).std(axis=1, ddof=1)
    misleading = variation[:, pair.feature_kind == "misleading"].mean(axis=1)
    dynamic = variation[:, pair.feature_kind == "dynamic"].mean(axis=1)
    # Misleading features change their activity from stretch to stretch, dynamic ones not.
    spread = lambda v: np.percentile(v, 90) / np.percentile(v, 10)  # noqa: E731
    assert spread(misleading) > 3 * spread(dynamic)


def test_only_place_features_are_shared_by_the_traverses(pair):
    def correlation(a, b):
        a = a - a.mean(axis=0)
        b = b - b.mean(axis=0)
        denominator = np.sqrt((a * a).sum(axis=0) * (b * b).sum(axis=0))
        return (a * b).sum(axis=0) / np.where(denominator > 0, denominator, 1.0)

    shared = correlation(pair.query.astype(np.float64), pair.reference.astype(np.float64))
    assert np.median(shared[pair.place_features]) > 0.5
    assert np.median(np.abs(shared[~pair.place_features])) < 0.05


def test_query_conditions_are_invisible_in_the_reference_but_hurt_the_query(pair):
    place = pair.place_features
    discrepancy = np.abs(np.log1p(pair.query[:, place]) - np.log1p(pair.reference[:, place]))
    assert _spearman(pair.query_condition, discrepancy.mean(axis=1)) > 0.5
    chunks = make_chunks(3000)
    variation = np.asarray(chunks.reference_windows(pair.reference)).std(axis=1, ddof=1)
    condition = _window_means(pair.query_condition, chunks)
    richness = _window_means(pair.scenery_rate * pair.texture, chunks)
    # The reference's variation tracks the scenery far better than the query's conditions.
    mean_variation = variation[:, place].mean(axis=1)
    assert abs(_spearman(mean_variation, condition)) < _spearman(mean_variation, richness) - 0.4


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_required_lengths_spread_over_the_grid(seed):
    pair = make_traverse_pair(3000, 256, random_state=seed)
    sweep = sequence_sweep(
        pair.query, pair.reference, pair.ground_truth, make_chunks(3000), progress=False
    )
    required = sweep.required_lengths(pair.recommended_target_recall)
    share = np.array([(required == length).mean() for length in sweep.lengths])
    assert (share >= 0.02).sum() >= 6
    assert share.max() < 0.65
    assert share[0] > 0.1
    assert share[sweep.lengths >= 11].sum() > 0.05
    # Longer sequences help on average, as in the paper's sweeps.
    assert np.all(np.diff(sweep.mean_recall()[:6]) > 0)


def test_required_lengths_follow_the_visible_richness(pair):
    chunks = make_chunks(3000)
    sweep = sequence_sweep(pair.query, pair.reference, pair.ground_truth, chunks, progress=False)
    required = sweep.required_lengths(pair.recommended_target_recall)
    variation = np.asarray(chunks.reference_windows(pair.reference)).std(axis=1, ddof=1)
    assert _spearman(variation[:, pair.place_features].mean(axis=1), required) < -0.6


@settings(max_examples=15, deadline=None)
@given(
    n_frames=st.integers(2, 400),
    n_features=st.integers(64, 200),
    place_fraction=st.floats(0.01, 1.0),
    seed=st.integers(0, 2**31 - 2),
)
def test_any_valid_size_generates(n_frames, n_features, place_fraction, seed):
    pair = make_traverse_pair(
        n_frames, n_features, place_fraction=place_fraction, random_state=seed
    )
    assert pair.query.shape == pair.reference.shape == (n_frames, n_features)
    assert pair.ground_truth.shape == (n_frames, n_frames)
    assert pair.query.min() >= 0 and np.isfinite(pair.query).all()
    assert pair.place_features.sum() >= 1
    assert len(pair.segment) == n_frames and pair.segment[0] == 0


def invalid(name, rule, got):
    """The message (a regex) of scikit-learn's ``validate_params`` when make_traverse_pair's
    parameter ``name`` is refused: it must be ``rule`` and got ``got``."""
    return rf"The '{name}' parameter of make_traverse_pair must be {rule}\. Got {got} instead\."


FRACTION = r"a float in the range \(0\.0, 1\.0\]"


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_frames": 1}, ValueError, invalid("n_frames", r"an int in the range \[2, inf\)", "1")),
        ({"n_frames": 100.0}, TypeError, invalid("n_frames", r"an int in .*", "100.0")),
        ({"n_frames": True}, TypeError, invalid("n_frames", r"an int in .*", "True")),
        (
            {"n_features": 63},
            ValueError,
            invalid("n_features", r"an int in the range \[64, inf\)", "63"),
        ),
        (
            {"difficulty": "extreme"},
            ValueError,
            invalid("difficulty", "a str among .*", "'extreme'"),
        ),
        ({"difficulty": 0.5}, ValueError, invalid("difficulty", "a str among .*'easy'.*", "0.5")),
        ({"place_fraction": 0.0}, ValueError, invalid("place_fraction", FRACTION, "0.0")),
        ({"place_fraction": 1.5}, ValueError, invalid("place_fraction", FRACTION, "1.5")),
        ({"place_fraction": np.nan}, ValueError, invalid("place_fraction", FRACTION, "nan")),
        (
            {"mean_segment_length": 10},
            ValueError,
            invalid("mean_segment_length", r"a finite float in the range \[30\.0, inf\)", "10"),
        ),
        (
            {"mean_segment_length": np.inf},
            ValueError,
            invalid("mean_segment_length", r"a finite float in the range \[30\.0, inf\)", "inf"),
        ),
        (
            {"tolerance": -1},
            ValueError,
            invalid("tolerance", r"an int in the range \[0, inf\)", "-1"),
        ),
        (
            {"random_state": "seed"},
            ValueError,
            invalid("random_state", ".*RandomState.*", "'seed'"),
        ),
    ],
)
def test_bad_parameters(kwargs, error, match):
    arguments = {"n_frames": 100, "n_features": 64, **kwargs}
    with pytest.raises(error, match=match):
        make_traverse_pair(**arguments)


# A pair that cannot fit in memory is refused at once.


@pytest.mark.parametrize("n_frames, n_features", [(10**12, 64), (2 * 10**9, 1024)])
def test_a_pair_beyond_memory_is_refused_before_any_work(n_frames, n_features):
    began = time.perf_counter()
    with pytest.raises(ValueError, match=r"needs [\d,.]+ GiB for its two float32 traverses"):
        make_traverse_pair(n_frames, n_features)
    assert time.perf_counter() - began < 1.0
