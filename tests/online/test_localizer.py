"""OnlineLocalizer against the offline sweep with trailing sequences and against the plain
loops of the Definitions page (def-online): windows, velocities, slopes, contrast, selectors."""

import math
import tracemalloc

import numpy as np
import pytest
from oracle import oracle_run, trailing_match
from routes import chunk_windows, frame_similarity, trailing_sweep_outcomes, walk
from sklearn.base import BaseEstimator
from sklearn.pipeline import Pipeline
from sklearn.tree import DecisionTreeRegressor

from skvprseq import (
    AppearanceVariation,
    FixedSeqLength,
    OnlineLocalizer,
    QueryAdaptiveLength,
    SeqLengthModulator,
    aligned_windows,
    as_ground_truth,
    ground_truth_from_tolerance,
    make_chunks,
    sequence_sweep,
)

# Exactness against the offline sweep.


@pytest.mark.slow
@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
def test_matches_the_trailing_sweep_on_non_overlapping_chunks(metric, paper_lengths, oracle):
    query, reference = walk(330, 24, seed=1)
    truth = ground_truth_from_tolerance(330, tolerance=2)
    # The first chunk starts the traverse: its first queries have a short history.
    chunks = make_chunks(330, size=30, step=30)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=paper_lengths,
        metric=metric,
        alignment="trailing",
        per_query=True,
        exclusion=2,
        progress=False,
    )
    windows = chunk_windows(chunks)
    similarity = frame_similarity(oracle, metric, query, reference)
    # The sweep's float32 |q|^2 + |r|^2 - 2 q.r loses a few more digits than the localizer's
    # (centered on the newest query frame): compare it to the loops, not to each other, tightly.
    tolerance = 1e-5 if metric == "cosine" else 1e-4
    for column, length in enumerate(paper_lengths):
        result = OnlineLocalizer(reference, length=int(length), metric=metric).localize(
            query, windows
        )
        correct = truth[np.arange(330), result.reference].reshape(11, 30)
        np.testing.assert_array_equal(correct, sweep.correct[:, :, column])
        np.testing.assert_allclose(
            result.confidence.reshape(11, 30),
            sweep.confidence[:, :, column],
            rtol=tolerance,
            atol=tolerance,
        )
        assert np.all(result.length == length)
        if length in (1, 5, 21):
            best, confidence, score = oracle_run(similarity, windows, np.full(330, length))
            np.testing.assert_array_equal(result.reference, best)
            np.testing.assert_allclose(result.confidence, confidence, rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(result.score, score, rtol=1e-5, atol=1e-5)


def test_exact_ties_go_to_the_smallest_reference_bit_for_bit(paper_lengths, oracle):
    # +-1 descriptors of 16 features: unit rows are +-1/4, so every cosine similarity, sum
    # and mean is exact, whatever the summation order: the sweep and the localizer must agree
    # to the last bit, confidences included.
    rng = np.random.default_rng(2)
    reference = rng.choice([-1.0, 1.0], size=(120, 16)).astype(np.float32)
    reference[60:90] = reference[20:50]  # a stretch seen twice: its sequences tie exactly
    query = reference.copy()
    query[::7] = rng.choice([-1.0, 1.0], size=(18, 16))  # and a few frames that differ
    chunks = make_chunks(120, size=120, step=1)  # one window, the whole traverse
    windows = chunk_windows(chunks)
    similarity = oracle.cosine(query, reference)
    for length in paper_lengths[:6]:
        best, confidence, _ = oracle_run(similarity, windows, np.full(120, length))
        # The ground truth is the oracle's choice: correct means the same reference frame.
        truth = np.zeros((120, 120), dtype=bool)
        truth[np.arange(120), best] = True
        sweep = sequence_sweep(
            query,
            reference,
            truth,
            chunks,
            lengths=[length],
            alignment="trailing",
            per_query=True,
            progress=False,
        )
        result = OnlineLocalizer(reference, length=int(length)).localize(query, windows)
        assert sweep.correct.all()
        np.testing.assert_array_equal(result.reference, best)
        np.testing.assert_array_equal(result.confidence, sweep.confidence[0, :, 0])
        np.testing.assert_allclose(result.confidence, confidence, rtol=1e-6)
        # The repeated stretch really tied: its queries matched the first copy.
        tied = [t for t in range(60 + length - 1, 90) if t % 7]
        np.testing.assert_array_equal(result.reference[tied], np.array(tied) - 40)


@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
def test_identical_references_tie_with_integer_descriptors(metric, paper_lengths, oracle):
    # Integer descriptors with a repeated stretch; the queries repeat it exactly, so the two
    # copies tie and the smallest index must win, online as offline.
    rng = np.random.default_rng(3)
    reference = rng.integers(0, 4, size=(100, 12)).astype(np.float32)
    reference[55:80] = reference[10:35]
    query = reference.copy()
    chunks = make_chunks(100, size=100, step=1)  # one window holding both copies
    windows = chunk_windows(chunks)
    similarity = frame_similarity(oracle, metric, query, reference)
    for length in (1, 3, 7):
        best, _, _ = oracle_run(similarity, windows, np.full(100, length))
        truth = np.zeros((100, 100), dtype=bool)
        truth[np.arange(100), best] = True
        sweep = sequence_sweep(
            query,
            reference,
            truth,
            chunks,
            lengths=paper_lengths,
            metric=metric,
            alignment="trailing",
            per_query=True,
            progress=False,
        )
        result = OnlineLocalizer(reference, length=length, metric=metric).localize(query, windows)
        np.testing.assert_array_equal(result.reference, best)
        assert sweep.correct[0, :, list(paper_lengths).index(length)].all()
        tied = np.arange(55 + length - 1, 80)
        np.testing.assert_array_equal(result.reference[tied], tied - 45)


def test_traverse_start_and_reference_start_drop_the_missing_terms(oracle):
    query, reference = walk(60, 8, seed=4)
    similarity = oracle.cosine(query, reference)
    localizer = OnlineLocalizer(reference, length=21)
    for t in range(40):
        # Windows at the start of the reference: sequences reach before reference frame 0.
        window = (0, 12) if t % 2 else (max(0, t - 5), t + 6)
        match = localizer.step(query[t], window)
        best, confidence, score = trailing_match(similarity, t, window, 21)
        assert match.reference == best
        assert match.score == pytest.approx(score, rel=1e-5, abs=1e-6)
        assert match.confidence == pytest.approx(confidence, rel=1e-5, abs=1e-6)
        assert localizer.n_seen == t + 1


def test_windows_shorter_than_the_sequence_match_the_sweep(paper_lengths):
    query, reference = walk(240, 16, seed=5)
    truth = ground_truth_from_tolerance(240, tolerance=1)
    chunks = make_chunks(240, size=3, step=3)  # windows of 3 frames, sequences up to 21
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=paper_lengths,
        alignment="trailing",
        per_query=True,
        progress=False,
    )
    windows = chunk_windows(chunks)
    for column, length in enumerate(paper_lengths):
        result = OnlineLocalizer(reference, length=int(length)).localize(query, windows)
        correct = truth[np.arange(240), result.reference].reshape(80, 3)
        np.testing.assert_array_equal(correct, sweep.correct[:, :, column])
        np.testing.assert_allclose(
            result.confidence.reshape(80, 3), sweep.confidence[:, :, column], rtol=1e-5, atol=1e-6
        )


@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
def test_jumping_windows_of_any_size_match_the_loops(metric, oracle):
    # Windows that jump and change size reuse what the history covers and compute the rest.
    query, reference = walk(150, 10, seed=6)
    rng = np.random.default_rng(7)
    start = np.clip(np.arange(150) + rng.integers(-30, 30, size=150), 0, 140)
    stop = np.minimum(start + rng.integers(1, 40, size=150), 150)
    windows = np.c_[start, stop]
    windows[50:70] = np.c_[np.arange(50, 70), np.arange(50, 70) + 20]  # a sliding stretch
    similarity = frame_similarity(oracle, metric, query, reference)
    for length in (4, 21):
        result = OnlineLocalizer(reference, length=length, metric=metric).localize(query, windows)
        best, confidence, score = oracle_run(similarity, windows, np.full(150, length))
        np.testing.assert_array_equal(result.reference, best)
        np.testing.assert_allclose(result.confidence, confidence, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(result.score, score, rtol=1e-5, atol=1e-5)
    # Lengths that change from frame to frame, as a selector's do, share one history.
    selector = SizeSelector(lengths=(1, 4, 9, 21)).fit()
    localizer = OnlineLocalizer(reference, selector=selector, lengths=[1, 4, 9, 21], metric=metric)
    lengths = np.array([1, 4, 9, 21])[(windows[:, 1] - windows[:, 0]) % 4]
    result = localizer.localize(query, windows)
    np.testing.assert_array_equal(result.length, lengths)
    best, confidence, _ = oracle_run(similarity, windows, lengths)
    np.testing.assert_array_equal(result.reference, best)
    np.testing.assert_allclose(result.confidence, confidence, rtol=1e-5, atol=1e-5)


def test_an_exclusion_wider_than_the_window_means_the_window_and_costs_no_more():
    # No candidate lies farther than its window's width from the match: any wider exclusion
    # leaves no rival (+inf confidence), and must not size the mask (10**12 asked for
    # terabytes).
    query, reference = walk(120, 10, seed=6)
    rng = np.random.default_rng(8)
    start = np.clip(np.arange(120) + rng.integers(-20, 20, size=120), 0, 110)
    windows = np.c_[start, np.minimum(start + rng.integers(1, 40, size=120), 120)]

    def run(exclusion):
        localizer = OnlineLocalizer(reference, length=5, exclusion=exclusion)
        tracemalloc.start()
        try:
            return localizer.localize(query, windows), tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    usual, usual_peak = run(2)
    window, _ = run(39)  # the widest window holds 39 candidates: none farther than 38
    assert np.isinf(window.confidence).all() and np.isfinite(usual.confidence).any()
    for exclusion in (40, 5000, 10**12):
        wide, peak = run(exclusion)
        np.testing.assert_array_equal(wide.reference, usual.reference)
        np.testing.assert_array_equal(wide.confidence, window.confidence)
        np.testing.assert_array_equal(wide.score, usual.score)
        assert peak < 1.5 * usual_peak, (exclusion, peak, usual_peak)


def sped_up(n_query, ref_scale, n_features=16, seed=10, noise=0.6):
    """A reference route and a query that drives it ``ref_scale`` times as fast, with speed
    changes (0.7 to 1.3 of that) along the way."""
    rng = np.random.default_rng(seed)
    speed = ref_scale * (1 + 0.3 * np.sin(np.arange(n_query) / 15))
    place = np.concatenate([[0.0], np.cumsum(speed[:-1])])
    n_reference = int(place[-1]) + 40
    reference = np.cumsum(0.3 * rng.standard_normal((n_reference, n_features)), axis=0) + 2.0
    query = reference[np.round(place).astype(int)] + noise * rng.standard_normal(
        (n_query, n_features)
    )
    return query.astype(np.float32), reference.astype(np.float32), place


def assert_localizer_makes_the_trailing_sweeps_decisions(lengths, ref_scale, **options):
    """Feed a localizer with ``options`` (the matching settings) the windows of
    non-overlapping chunks of a route at ``ref_scale``, one frame at a time, at every length of
    ``lengths``: it must make the per-query trailing sweep's decisions and confidences.
    Returns the sweep and the last localizer."""
    query, reference, place = sped_up(240, ref_scale)
    pairs = [
        (i, j)
        for i, p in enumerate(place)
        for j in range(int(p) - 2, int(p) + 3)
        if 0 <= j < len(reference)
    ]
    truth = as_ground_truth(np.array(pairs), 240, len(reference))
    chunks = make_chunks(240, size=24, step=24, n_reference=len(reference), ref_scale=ref_scale)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=lengths,
        alignment="trailing",
        per_query=True,
        progress=False,
        **options,
    )
    windows = chunk_windows(chunks)
    for column, length in enumerate(lengths):
        localizer = OnlineLocalizer(
            reference, length=length, lengths=lengths, ref_scale=ref_scale, **options
        )
        result = localizer.localize(query, windows)
        correct = truth[np.arange(240), result.reference].reshape(10, 24)
        np.testing.assert_array_equal(correct, sweep.correct[:, :, column])
        np.testing.assert_allclose(
            result.confidence.reshape(10, 24),
            sweep.confidence[:, :, column],
            rtol=1e-4,
            atol=1e-4,
        )
    return sweep, localizer


@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
@pytest.mark.parametrize(
    ("ref_scale", "velocities", "enhance"),
    [
        (1.0, (0.7, 1.0, 1.4), None),
        (2.0, (0.8, 1.0, 1.25), None),
        (1.5, (1.0,), 3),
        (1.0, (0.75, 1.3), 5),
    ],
)
def test_velocities_slopes_and_contrast_match_the_trailing_sweep(
    metric, ref_scale, velocities, enhance
):
    # Fed frame by frame with the windows of non-overlapping chunks, the localizer makes the
    # sweep's decisions with the same velocities, slope and contrast enhancement.
    sweep, _ = assert_localizer_makes_the_trailing_sweeps_decisions(
        [1, 4, 9, 21], ref_scale, metric=metric, velocities=velocities, enhance=enhance
    )
    assert sweep.recall[:, -1].mean() > sweep.recall[:, 0].mean()  # sequences help


def test_sliding_windows_with_velocities_reuse_the_history(paper_lengths):
    # Windows that follow the route: each frame's similarities are computed for the
    # references its later terms will need, and the matches equal a fresh computation's.
    query, reference, place = sped_up(120, 1.0, seed=11)
    centre = np.round(place).astype(int)
    windows = np.c_[np.clip(centre - 20, 0, None), np.minimum(centre + 20, len(reference))]
    options = dict(length=21, velocities=(0.6, 0.8, 1.0, 1.25, 1.6))
    streamed = OnlineLocalizer(reference, **options).localize(query, windows)
    checked = np.arange(0, 120, 4)
    fresh = []
    for t in checked:
        # A new localizer per frame, fed the frames before: nothing reused between windows.
        localizer = OnlineLocalizer(reference, **options)
        for s in range(max(0, t - 20), t):
            localizer.step(query[s], windows[t])
        fresh.append(localizer.step(query[t], windows[t]).reference)
    np.testing.assert_array_equal(streamed.reference[checked], fresh)


def test_float64_and_memory_mapped_inputs_give_the_same_matches(tmp_path):
    query, reference = walk(200, 16, seed=8)
    windows = aligned_windows(200, size=30)
    expected = OnlineLocalizer(reference, length=9).localize(query, windows)
    np.save(tmp_path / "query.npy", query)
    np.save(tmp_path / "reference.npy", reference)
    mapped = np.load(tmp_path / "reference.npy", mmap_mode="r")
    result = OnlineLocalizer(mapped, length=9).localize(
        np.load(tmp_path / "query.npy", mmap_mode="r"), windows
    )
    np.testing.assert_array_equal(result.reference, expected.reference)
    np.testing.assert_array_equal(result.confidence, expected.confidence)
    as_float64 = OnlineLocalizer(reference.astype(np.float64), length=9)
    np.testing.assert_array_equal(
        as_float64.localize(query.astype(np.float64), windows).score, expected.score
    )


def test_step_reset_and_localize_agree():
    query, reference = walk(120, 8, seed=9)
    windows = aligned_windows(120, size=20)
    localizer = OnlineLocalizer(reference, length=7)
    whole = localizer.localize(query, windows)
    assert localizer.n_seen == 120
    again = localizer.localize(query, windows)  # reset=True: a new traverse
    np.testing.assert_array_equal(again.reference, whole.reference)
    localizer.reset()
    steps = [localizer.step(query[t], windows[t]) for t in range(120)]
    assert [match.reference for match in steps] == whole.reference.tolist()
    assert steps[5] == whole[5]
    # Block by block with reset=False continues the history.
    localizer.localize(query[:50], windows[:50])
    rest = localizer.localize(query[50:], windows[50:], reset=False)
    np.testing.assert_array_equal(rest.score, whole.score[50:])
    # One window for every query.
    single = localizer.localize(query, np.array([10, 40]))
    assert np.all((single.reference >= 10) & (single.reference < 40))


# Selectors.


@pytest.mark.parametrize("evidence", ["mean", "sum"])
def test_query_adaptive_choice_equals_predict_on_the_offline_confidences(paper_lengths, evidence):
    query, reference = walk(600, 20, seed=10, noise=1.6)
    chunks = make_chunks(600, size=30, step=30)
    sweep, truth = trailing_sweep_outcomes(query, reference, chunks, paper_lengths)
    # What the threshold bounds: the confidence, or the confidence times the frames the
    # sequence holds (fewer than the length at the traverse's start).
    scale = sweep.frames if evidence == "sum" else 1.0
    values = sweep.confidence * scale
    # A threshold in a gap between the calibration values: none is within float32 noise of
    # it, so every choice must be the same.
    values = np.unique(values[np.isfinite(values)])
    gaps = np.flatnonzero(np.diff(values) > 1e-4)
    middle = gaps[np.argmin(np.abs(gaps - len(values) // 2))]
    given = float(values[middle] + values[middle + 1]) / 2
    options = {"evidence": evidence}
    outcomes = (sweep.confidence, sweep.correct)
    fitted = QueryAdaptiveLength(target_recall=0.7, **options)
    fitted.fit(*outcomes, frames=sweep.frames)
    for adaptive in (
        QueryAdaptiveLength(given, **options).fit(*outcomes, frames=sweep.frames),
        fitted,
    ):
        expected = adaptive.predict(sweep.confidence, frames=sweep.frames)
        result = OnlineLocalizer(reference, selector=adaptive).localize(
            query, chunk_windows(chunks)
        )
        lengths = result.length.reshape(20, 30)
        # The fitted threshold is a quantile of the confidences: a query whose confidence at
        # some length lies within float32 noise of it may go either way, the others may not.
        noise = 2e-6 * scale
        clear = (np.abs(sweep.confidence * scale - adaptive.threshold_) > noise).all(axis=-1)
        assert clear.mean() > 0.97
        np.testing.assert_array_equal(lengths[clear], expected[clear])
        columns = np.searchsorted(paper_lengths, expected)
        offline = np.take_along_axis(sweep.correct, columns[..., None], axis=-1)[..., 0]
        correct = truth[np.arange(600), result.reference].reshape(20, 30)
        np.testing.assert_array_equal(correct[clear], offline[clear])
        assert 1 < len(np.unique(result.length))  # the choice really varies


def test_summed_evidence_online_counts_the_frames_seen_since_the_reset(oracle):
    # On the first frames (and after a reset) a trailing sequence holds only the frames
    # seen: the summed evidence is the confidence times min(L, frames seen), not times L.
    lengths = [1, 3, 5, 9]
    query, reference = walk(120, 12, seed=21, noise=1.6)
    chunks = make_chunks(120, size=120)
    sweep, _ = trailing_sweep_outcomes(query, reference, chunks, lengths)
    seen = np.arange(1, 121)[:, None]
    frames = np.minimum(lengths, seen)[None]
    summed = sweep.confidence * frames
    # The first frame's sequences all hold that one frame, of confidence c at every length:
    # a threshold of 2.5 c is never reached there, though c times 3 passes it.
    first = float(sweep.confidence[0, 0, 0])
    assert 0 < first < np.inf and np.all(sweep.confidence[0, 0] == first)
    threshold = 2.5 * first
    assert np.abs(summed - threshold).min() > 1e-6
    adaptive = QueryAdaptiveLength(threshold, lengths=lengths, evidence="sum")
    adaptive.fit(sweep.confidence, sweep.correct)
    expected = oracle.adaptive_lengths(sweep.confidence, threshold, lengths, "sum", frames=frames)
    # Times the nominal length, the start would stop earlier: the case the test is for.
    nominal = oracle.adaptive_lengths(sweep.confidence, threshold, lengths, "sum")
    assert expected[0, 0] == 9 and nominal[0, 0] == 3
    localizer = OnlineLocalizer(reference, selector=adaptive, lengths=lengths)
    windows = chunk_windows(chunks)
    result = localizer.localize(query, windows)
    np.testing.assert_array_equal(result.length, expected[0])
    # After a reset the frames seen count from the reset: as a localizer started there.
    localizer.reset()
    again = localizer.localize(query[60:], windows[60:])
    fresh = OnlineLocalizer(reference, selector=adaptive, lengths=lengths)
    np.testing.assert_array_equal(again.length, fresh.localize(query[60:], windows[60:]).length)
    assert (again.length[:9] != result.length[60:69]).any()


@pytest.mark.parametrize("ref_scale, velocities", [(1.0, (1.0,)), (0.5, (1.0,)), (2.0, (0.6, 1.6))])
def test_an_online_length_is_bounded_by_what_the_reference_holds(ref_scale, velocities):
    # The history holds L frames: a length whose oldest frames match no reference frame at
    # any velocity is refused at once (a length of 10 000 000 grew memory for a minute).
    reference = np.random.default_rng(0).random((40, 3))
    slope = ref_scale * min(velocities)
    # The oldest frame of age a reaches j + floor(0.5 - slope a) for candidates j < 40.
    longest = max(
        a + 1 for a in range(1000) if any(j + math.floor(0.5 - slope * a) >= 0 for j in range(40))
    )
    options = {"ref_scale": ref_scale, "velocities": velocities}
    OnlineLocalizer(reference, length=longest, **options)
    with pytest.raises(ValueError, match=f"length asks for sequences of up to {longest + 1} "):
        OnlineLocalizer(reference, length=longest + 1, **options)
    with pytest.raises(ValueError, match=f"lengths asks for .* longer than the {longest} a "):
        OnlineLocalizer(
            reference,
            selector=QueryAdaptiveLength(0.1, lengths=[1, longest + 1]).fit(
                np.zeros((1, 1, 2)), np.ones((1, 1, 2), dtype=bool)
            ),
            lengths=[1, longest + 1],
            **options,
        )
    with pytest.raises(ValueError, match="longer than the"):
        OnlineLocalizer(reference, length=10**12, lengths=[1, 10**12], **options)


def test_query_adaptive_stops_at_the_longest_length():
    query, reference = walk(80, 8, seed=11)
    adaptive = QueryAdaptiveLength(1e30, lengths=[1, 2, 5]).fit(
        np.zeros((1, 2, 3)), np.ones((1, 2, 3), dtype=bool)
    )
    result = OnlineLocalizer(reference, selector=adaptive, lengths=[1, 2, 5]).localize(
        query, aligned_windows(80, size=10)
    )
    assert np.all(result.length == 5)
    fixed = OnlineLocalizer(reference, length=5, lengths=[1, 2, 5]).localize(
        query, aligned_windows(80, size=10)
    )
    np.testing.assert_array_equal(result.score, fixed.score)


def test_modulator_path_equals_predict_on_the_windows(paper_lengths):
    query, reference = walk(500, 12, seed=12, noise=1.4)
    reference[200:300] *= np.linspace(0.5, 3, 12, dtype=np.float32)  # harder places
    chunks = make_chunks(500, size=40, step=10)
    sweep, _ = trailing_sweep_outcomes(query, reference, chunks, paper_lengths)
    model = Pipeline(
        [("variation", AppearanceVariation()), ("regress", DecisionTreeRegressor(random_state=0))]
    )
    modulator = SeqLengthModulator(model, target_recall=0.8).fit(
        chunks.reference_windows(reference), sweep.recall
    )
    windows = aligned_windows(500, size=40)
    expected = modulator.predict([reference[start:stop] for start, stop in windows])
    assert len(np.unique(expected)) > 1
    localizer = OnlineLocalizer(reference, selector=modulator)
    result = localizer.localize(query, windows)
    np.testing.assert_array_equal(result.length, expected)
    # Each frame's match is the one of a fixed-length localizer at that frame's length.
    for length in np.unique(expected):
        fixed = OnlineLocalizer(reference, length=int(length)).localize(query, windows)
        chosen = expected == length
        np.testing.assert_array_equal(result.reference[chosen], fixed.reference[chosen])
        np.testing.assert_array_equal(result.confidence[chosen], fixed.confidence[chosen])
    # Frame by frame, through the per-window cache, the same.
    localizer.reset()
    steps = [localizer.step(query[t], windows[t]) for t in range(500)]
    assert [match.length for match in steps] == expected.tolist()
    assert [match.reference for match in steps] == result.reference.tolist()


class SizeSelector(BaseEstimator):
    """Predicts the grid length number ``window size % n_lengths``; records what it was given."""

    def __init__(self, lengths=(1, 3, 5)):
        self.lengths = lengths

    def fit(self, X=None, y=None):
        self.lengths_ = np.asarray(self.lengths)
        self.calls_ = []
        return self

    def predict(self, X):
        self.calls_.append([np.array(window) for window in X])
        return np.array([self.lengths_[len(w) % len(self.lengths_)] for w in X])


def test_the_modulator_sees_each_distinct_window_once():
    _, reference = walk(50, 4, seed=13)
    selector = SizeSelector().fit()
    localizer = OnlineLocalizer(reference, selector=selector, lengths=[1, 3, 5])
    assert localizer.step(reference[0], (10, 12)).length == 5
    assert localizer.step(reference[1], (10, 12)).length == 5
    localizer.reset()  # the cache depends on the reference only
    assert localizer.step(reference[2], [10, 12]).length == 5
    assert len(selector.calls_) == 1
    np.testing.assert_array_equal(selector.calls_[0][0], reference[10:12])
    windows = np.array([[0, 1], [10, 12], [0, 1], [5, 20]])
    result = localizer.localize(reference[:4], windows)
    assert result.length.tolist() == [3, 5, 3, 1]
    assert [len(call) for call in selector.calls_] == [1, 2]  # (0, 1) and (5, 20), once


def test_fixed_seq_length_as_a_selector():
    query, reference = walk(90, 8, seed=14)
    fixed = FixedSeqLength(7).fit([0, 0], np.full((2, 11), 0.5))
    windows = aligned_windows(90, size=15)
    result = OnlineLocalizer(reference, selector=fixed).localize(query, windows)
    expected = OnlineLocalizer(reference, length=7).localize(query, windows)
    assert np.all(result.length == 7)
    np.testing.assert_array_equal(result.reference, expected.reference)


def test_selector_predictions_off_the_grid_are_an_error():
    _, reference = walk(30, 4, seed=15)

    class OffGrid(SizeSelector):
        def predict(self, X):
            return np.full(len(X), 4)

    localizer = OnlineLocalizer(reference, selector=OffGrid().fit(), lengths=[1, 3, 5])
    with pytest.raises(ValueError, match=r"the selector's predicted lengths must be lengths of"):
        localizer.step(reference[0], (0, 5))


def test_windows_stepping_back_and_forth_make_the_oracles_decisions(oracle):
    # Noisy positions give windows that step back a few frames as often as forward: the
    # reference rows the localizer holds must follow them both ways.
    query, reference = walk(300, 8, seed=21)
    rng = np.random.default_rng(4)
    centres = np.clip(np.arange(300) + rng.integers(-6, 7, size=300), 0, 299)
    sizes = rng.integers(5, 40, size=300)
    windows = np.c_[np.maximum(centres - sizes // 2, 0), np.minimum(centres + sizes, 300)]
    windows[150] = (0, 300)  # and one jump to the whole reference, and back
    result = OnlineLocalizer(reference, length=5).localize(query, windows)
    best, confidence, _ = oracle_run(oracle.cosine(query, reference), windows, np.full(300, 5))
    np.testing.assert_array_equal(result.reference, best)
    np.testing.assert_allclose(result.confidence, confidence, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize(
    ("ref_scale", "speed_range", "enhance"),
    [(1.0, (0.6, 1.6), None), (2.0, (0.6, 1.6), None), (1.0, (0.5, 2.0), 3)],
)
def test_a_speed_range_matches_the_trailing_sweep_frame_by_frame(ref_scale, speed_range, enhance):
    # Every velocity e / (L - 1) of each length: the localizer fed frame by frame with the
    # windows of the chunks makes the sweep's decisions, at every length of the grid.
    sweep, localizer = assert_localizer_makes_the_trailing_sweeps_decisions(
        [1, 2, 5, 11, 21], ref_scale, speed_range=speed_range, enhance=enhance
    )
    assert localizer.speed_range == speed_range
    assert f"speed_range={speed_range}" in repr(localizer)
    assert sweep.recall[:, -1].mean() > sweep.recall[:, 0].mean()


def test_a_speed_range_with_a_precomputed_history_is_exact(oracle):
    # Integer similarities (descriptors one-hot over 4 levels make cosines of 0 or 1): the
    # localizer's scores equal the plain loop's means over each length's velocities.
    rng = np.random.default_rng(3)
    n_query, n_reference = 50, 70
    reference = np.eye(4, dtype=np.float32)[rng.integers(0, 4, n_reference)]
    query = np.eye(4, dtype=np.float32)[rng.integers(0, 4, n_query)]
    similarity = oracle.cosine(query, reference)
    localizer = OnlineLocalizer(reference, length=9, lengths=[1, 3, 9], speed_range=(0.6, 1.6))
    for t in range(n_query):
        window = (max(0, t - 10), min(n_reference, t + 12))
        match = localizer.step(query[t], window)
        scores = [
            max(
                oracle.trajectory_score(similarity, t, j, 9, "trailing", v)
                for v in oracle.speed_range_velocities(9, 0.6, 1.6)
            )
            for j in range(*window)
        ]
        best = int(np.argmax(scores))  # the first of the best
        assert match.reference == window[0] + best, t
        assert match.score == np.float32(scores[best])


def test_speed_range_bad_input(small):
    with pytest.raises(ValueError, match="give velocities or speed_range, not both"):
        OnlineLocalizer(small, length=3, velocities=(1.0,), speed_range=(0.6, 1.6))
    for bad, error, match in [
        ((1.6, 0.6), ValueError, "lo < hi"),
        ((0.0, 1.0), ValueError, "lo > 0"),
        ((0.5, np.inf), ValueError, "finite"),
        (1.0, TypeError, "speed_range"),
    ]:
        with pytest.raises(error, match=match):
            OnlineLocalizer(small, length=3, speed_range=bad)
