import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from skvprseq import (
    PatchNormalizedThumbnail,
    QueryAdaptiveLength,
    ground_truth_from_tolerance,
    make_chunks,
    sects_score,
    sequence_sweep,
)
from skvprseq._compat import InvalidParameterError
from skvprseq.datasets import load_image_folder
from skvprseq.model._coverage import coverage_bound, worst_stretch

LENGTHS = [1, 3, 5, 9]


@st.composite
def outcomes(draw, max_chunks=6, max_queries=5):
    """Per-query confidences (some unrivalled: +inf) and outcomes of a few chunks."""
    shape = (draw(st.integers(1, max_chunks)), draw(st.integers(1, max_queries)), len(LENGTHS))
    finite = st.floats(0, 1, width=32)
    confidence = draw(arrays(np.float32, shape, elements=st.one_of(finite, st.just(np.inf))))
    correct = draw(arrays(np.bool_, shape))
    return confidence, correct


def plain_trade_off(oracle, confidence, correct, threshold, target, evidence="mean"):
    """Sects %, median and mean length of one threshold, from the definitions."""
    chosen = oracle.adaptive_lengths(confidence, threshold, LENGTHS, evidence)
    recall = oracle.per_query_recall(correct, chosen, LENGTHS)
    sects = 100.0 * sum(r >= target for r in recall) / len(recall)
    values = chosen.ravel().tolist()
    return sects, oracle.median(values), sum(values) / len(values)


@given(case=outcomes(), threshold=st.floats(0, 1.2))
def test_predict_is_the_shortest_length_reaching_the_threshold(oracle, case, threshold):
    confidence, correct = case
    adaptive = QueryAdaptiveLength(threshold, lengths=LENGTHS).fit(confidence, correct)
    assert adaptive.threshold_ == threshold and adaptive.calibration_ == {}
    np.testing.assert_array_equal(
        adaptive.predict(confidence), oracle.adaptive_lengths(confidence, threshold, LENGTHS)
    )
    sects, _, _ = plain_trade_off(oracle, confidence, correct, threshold, 0.5)
    assert adaptive.score(confidence, correct) == pytest.approx(sects, abs=1e-12)


@given(case=outcomes(), threshold=st.floats(0, 12))
def test_summed_evidence_is_the_confidence_times_the_length(oracle, case, threshold):
    confidence, correct = case
    adaptive = QueryAdaptiveLength(threshold, lengths=LENGTHS, evidence="sum")
    adaptive.fit(confidence, correct)
    expected = oracle.adaptive_lengths(confidence, threshold, LENGTHS, evidence="sum")
    np.testing.assert_array_equal(adaptive.predict(confidence), expected)
    sects, _, _ = plain_trade_off(oracle, confidence, correct, threshold, 0.5, "sum")
    assert adaptive.score(confidence, correct) == pytest.approx(sects, abs=1e-12)


@given(case=outcomes(), threshold=st.floats(0, 12), data=st.data())
def test_summed_evidence_counts_the_frames_a_sequence_holds(oracle, case, threshold, data):
    # Near the traverse's start a sequence of length L holds fewer frames: the sum is the
    # confidence times the frames it holds, not times L.
    confidence, correct = case
    frames = np.stack(
        [
            data.draw(arrays(np.int64, confidence.shape[:2], elements=st.integers(1, L)))
            for L in LENGTHS
        ],
        axis=-1,
    )
    adaptive = QueryAdaptiveLength(threshold, lengths=LENGTHS, evidence="sum")
    adaptive.fit(confidence, correct, frames=frames)
    expected = oracle.adaptive_lengths(confidence, threshold, LENGTHS, "sum", frames=frames)
    np.testing.assert_array_equal(adaptive.predict(confidence, frames=frames), expected)
    columns = np.searchsorted(LENGTHS, expected)
    recall = np.take_along_axis(correct, columns[..., None], axis=-1)[..., 0].mean(axis=1)
    sects = 100.0 * np.mean(recall >= 0.5 - 1e-9)
    assert adaptive.score(confidence, correct, frames=frames) == pytest.approx(sects, abs=1e-12)
    # Mean evidence does not look at the frames.
    mean = QueryAdaptiveLength(threshold / 9, lengths=LENGTHS).fit(confidence, correct)
    np.testing.assert_array_equal(mean.predict(confidence, frames=frames), mean.predict(confidence))


def test_the_first_frame_does_not_pass_a_summed_threshold_on_one_frame():
    # The issue's case: confidence 0.139 on the first frame passed a threshold of 0.5 "at
    # length 5" (0.139 x 5 = 0.695) from one frame. Counted right, 0.139 x 1 does not.
    confidence = np.array([[[0.139, 0.139, 0.139, 0.139]]])
    correct = np.ones_like(confidence, dtype=bool)
    adaptive = QueryAdaptiveLength(0.5, lengths=LENGTHS, evidence="sum").fit(confidence, correct)
    assert adaptive.predict(confidence).tolist() == [[5]]
    first_frame = np.ones_like(confidence, dtype=np.int64)
    assert adaptive.predict(confidence, frames=first_frame).tolist() == [[9]]


@pytest.mark.parametrize(
    "frames, error, match",
    [
        (np.ones((1, 1, 4)), TypeError, "frames must hold integer frame counts"),
        (np.ones((1, 2, 4), dtype=int), ValueError, r"frames must have the shape of confidence"),
        (np.zeros((1, 1, 4), dtype=int), ValueError, "frames must count each sequence's frames"),
        (np.full((1, 1, 4), 2), ValueError, "from 1 to its length"),
        (np.array([[["a"] * 4]]), TypeError, "frames must hold real numbers"),
    ],
)
def test_frames_are_checked(frames, error, match):
    confidence = np.full((1, 1, 4), 0.2)
    adaptive = QueryAdaptiveLength(0.5, lengths=LENGTHS, evidence="sum")
    with pytest.raises(error, match=match):
        adaptive.fit(confidence, confidence > 0, frames=frames)
    adaptive.fit(confidence, confidence > 0)
    with pytest.raises(error, match=match):
        adaptive.predict(confidence, frames=frames)


def test_summed_evidence_lets_a_longer_sequence_stop_on_a_smaller_gap():
    # One query whose gap per frame shrinks from 0.3 to 0.1 while the summed gap grows.
    confidence = np.array([[[0.3, 0.2, 0.15, 0.1]]], dtype=np.float32)
    correct = np.ones_like(confidence, dtype=bool)
    mean = QueryAdaptiveLength(0.5, lengths=LENGTHS).fit(confidence, correct)
    summed = QueryAdaptiveLength(0.5, lengths=LENGTHS, evidence="sum").fit(confidence, correct)
    # Mean: no length reaches 0.5, so the longest; sum: 0.3, 0.6, ...: length 3 stops.
    assert mean.predict(confidence).tolist() == [[9]]
    assert summed.predict(confidence).tolist() == [[3]]


@pytest.mark.parametrize("evidence", ["mean", "sum"])
@given(case=outcomes(), target=st.floats(0.1, 1.0))
def test_default_threshold_beats_the_curve_at_median_and_mean(oracle, case, target, evidence):
    confidence, correct = case
    adaptive = QueryAdaptiveLength(target_recall=target, lengths=LENGTHS, evidence=evidence)
    adaptive.fit(confidence, correct)
    table = correct.mean(axis=1)
    curve = oracle.operating_curve(table, LENGTHS, target)
    scores, costs = [], []
    for threshold in adaptive.calibration_["thresholds"]:
        sects, median, mean = plain_trade_off(
            oracle, confidence, correct, threshold, target, evidence
        )
        scores.append(
            min(
                sects - oracle.envelope_at(curve, LENGTHS, median),
                sects - oracle.envelope_at(curve, LENGTHS, mean),
            )
        )
        costs.append(mean)
    # The cheapest of the thresholds within a point of the best.
    close = [i for i, score in enumerate(scores) if score >= max(scores) - 1.0 - 1e-9]
    cheapest = min(costs[i] for i in close)
    chosen = list(adaptive.calibration_["thresholds"]).index(adaptive.threshold_)
    assert chosen in close and costs[chosen] == pytest.approx(cheapest)


def plain_chunk_outcomes(oracle, confidence, correct, threshold, target):
    """Per chunk of one threshold: whether it meets the target, and its mean length."""
    chosen = oracle.adaptive_lengths(confidence, threshold, LENGTHS)
    recall = oracle.per_query_recall(correct, chosen, LENGTHS)
    return [r >= target for r in recall], [float(np.mean(row)) for row in chosen]


@pytest.mark.parametrize("level", [None, 0.9])
@given(
    case=outcomes(max_chunks=12),
    target=st.floats(0.1, 1.0),
    coverage=st.floats(0.05, 1.0),
    block_size=st.integers(1, 3),
)
def test_coverage_threshold_is_the_cheapest_whose_bound_reaches_it(
    oracle, case, target, coverage, block_size, level
):
    confidence, correct = case
    adaptive = QueryAdaptiveLength(
        target_recall=target,
        lengths=LENGTHS,
        coverage=coverage,
        confidence_level=level,
        block_size=block_size,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        adaptive.fit(confidence, correct)
    thresholds = adaptive.calibration_["thresholds"]
    tables = [plain_chunk_outcomes(oracle, confidence, correct, t, target) for t in thresholds]
    met = np.array([m for m, _ in tables])
    costs = [float(np.mean(c)) for _, c in tables]
    sects = [100.0 * float(np.mean(m)) for m in met]
    # The bound and the worst stretch are tested against plain loops in test_coverage.py.
    bound = coverage_bound(met, block_size=block_size, confidence_level=level)
    n_chunks = met.shape[1]
    n_stretches = max(1, min(4, n_chunks // (2 * block_size)))
    bound = oracle.coverage_criterion(bound, worst_stretch(met, block_size), n_stretches, level)
    reaching = [i for i in range(len(thresholds)) if bound[i] >= 100 * coverage - 1e-9]
    if not oracle.enough_for_a_promise(n_chunks, block_size):
        reaching = []  # too little route: no promise, the safest threshold
    chosen = list(thresholds).index(adaptive.threshold_)
    if reaching:
        assert chosen in reaching
        assert costs[chosen] == pytest.approx(min(costs[i] for i in reaching))
        assert not caught
    else:
        # The safest: the highest bound, then the highest Sects %, then the cheapest.
        key = [(-bound[i], -sects[i], costs[i]) for i in range(len(thresholds))]
        assert key[chosen] == pytest.approx(min(key))
        assert "cannot be promised" in str(caught[0].message)
    assert adaptive.coverage_["supported"] == bool(reaching)
    np.testing.assert_array_equal(adaptive.coverage_["met"], met)
    np.testing.assert_allclose(adaptive.coverage_["criterion"], bound)


def test_candidates_span_always_shortest_to_always_longest():
    confidence = np.random.default_rng(0).random((3, 4, len(LENGTHS))).astype(np.float32)
    adaptive = QueryAdaptiveLength(lengths=LENGTHS).fit(confidence, confidence > 0.5)
    thresholds = adaptive.calibration_["thresholds"]
    assert thresholds[0] == 0 and thresholds[-1] == np.inf
    assert np.all(np.diff(thresholds) > 0)
    np.testing.assert_array_equal(
        QueryAdaptiveLength(0.0, lengths=LENGTHS)
        .fit(confidence, confidence > 0)
        .predict(confidence),
        1,
    )


@pytest.mark.parametrize(
    ("params", "args", "error", "match"),
    [
        ({}, (np.zeros((2, 3, 3)), np.zeros((2, 3, 3), bool)), ValueError, r"shape \(n_chunks"),
        ({}, (np.zeros((2, 3, 4)), np.zeros((2, 3, 4))), TypeError, "boolean per-query"),
        ({}, (np.zeros((2, 3, 4)), np.zeros((2, 2, 4), bool)), ValueError, "shape of confidence"),
        ({}, (np.full((1, 1, 4), np.nan), np.zeros((1, 1, 4), bool)), ValueError, "NaN"),
        ({}, (np.full((1, 1, 4), -np.inf), np.zeros((1, 1, 4), bool)), ValueError, "-inf"),
        ({}, (np.zeros((2, 4)), np.zeros((2, 4), bool)), ValueError, "3-D"),
        ({"threshold": 0.1, "coverage": 0.5}, None, ValueError, "not both"),
        ({"threshold": -1.0}, None, InvalidParameterError, "'threshold' parameter"),
        ({"coverage": 1.5}, None, InvalidParameterError, "'coverage' parameter"),
        ({"evidence": "max"}, None, InvalidParameterError, "'evidence' parameter"),
        ({"lengths": [3, 1, 5, 9]}, None, ValueError, "strictly increasing"),
    ],
)
def test_bad_input(params, args, error, match):
    if args is None:
        args = (np.zeros((2, 3, 4)), np.zeros((2, 3, 4), bool))
    with pytest.raises(error, match=match):
        QueryAdaptiveLength(**{"lengths": LENGTHS, **params}).fit(*args)


def test_predict_before_fit_and_on_another_grid():
    confidence = np.zeros((2, 3, 4))
    with pytest.raises(Exception, match="not fitted"):
        QueryAdaptiveLength(lengths=LENGTHS).predict(confidence)
    adaptive = QueryAdaptiveLength(0.5, lengths=LENGTHS).fit(confidence, confidence > 0)
    with pytest.raises(ValueError, match="one value per query and length"):
        adaptive.predict(np.zeros((2, 3, 5)))


@pytest.fixture(scope="module")
def nordland_sweep(nordland_folder):
    """The real Nordland half, swept with per-query outcomes (75-frame chunks, step 5)."""
    describe = PatchNormalizedThumbnail()
    query = describe.fit_transform(load_image_folder(nordland_folder / "winter"))
    reference = describe.fit_transform(load_image_folder(nordland_folder / "summer"))
    chunks = make_chunks(len(query), size=75, step=5)
    ground_truth = ground_truth_from_tolerance(len(query), tolerance=2)
    return sequence_sweep(query, reference, ground_truth, chunks, per_query=True, progress=False)


@pytest.mark.parametrize("evidence", ["mean", "sum"])
@pytest.mark.parametrize("target", [0.6, 0.7, 0.8])
def test_on_real_nordland_it_lies_above_the_fixed_lengths(nordland_sweep, target, evidence):
    # Calibrated on the first half of the chunks, tested on the second (a disjoint part of
    # the route but for the windows at the boundary).
    sweep = nordland_sweep
    half = len(sweep.recall) // 2
    adaptive = QueryAdaptiveLength(target_recall=target, evidence=evidence).fit(
        sweep.confidence[:half], sweep.correct[:half]
    )
    lengths = adaptive.predict(sweep.confidence[half:])
    sects = sects_score(sweep.correct[half:], lengths, lengths=sweep.lengths, target_recall=target)
    curve = 100 * (sweep.recall[half:] >= target).mean(axis=0)
    for statistic in (np.median, np.mean):
        assert sects > np.interp(statistic(lengths), sweep.lengths, curve) + 3
    assert sects >= 85
