import json
import math
import warnings

import numpy as np
import pytest

from skvprseq import (
    BlockedKFold,
    ProtocolReport,
    SeqLengthModulator,
    SweepResult,
    as_ground_truth,
    chunk_gap,
    chunks_from_ground_truth,
    chunks_from_positions,
    ground_truth_from_tolerance,
    make_chunks,
    operating_margin_score,
    paper_protocol,
    protocol_from_sweep,
    sequence_sweep,
    transfer_protocol,
)
from skvprseq.evaluation._matching import (
    CONTRAST_RADIUS,
    MIN_GAIN,
    SPEED_RANGE_SEARCH,
    VELOCITY_SEARCH,
)
from skvprseq.model._coverage import coverage_bound, worst_stretch


def plain_rows(oracle, sweep, predicted, ablation_predicted, target):
    """The table's numbers straight from the definitions (Definitions: def-fixed-baselines,
    def-operating-curve)."""
    n = len(sweep.recall)
    n_train, n_first_two = int(0.3 * n), int(0.5 * n)
    calibration, test = sweep.recall[:n_first_two], sweep.recall[n_first_two:]
    lengths = list(sweep.lengths)
    curve = oracle.operating_curve(test, lengths, target)
    ours = oracle.sects(test, predicted, lengths, target)
    median = float(np.median(predicted))
    train_len = oracle.fixed_train_length(calibration, lengths, target)
    match_len = oracle.snap([median], lengths)[0]
    reaching = [length for length, s in zip(lengths, curve) if s >= ours]
    rows = {
        "No Seq": (curve[0], 1),
        "Ours": (ours, median),
        "Fixed (Train Len)": (curve[lengths.index(train_len)], train_len),
        "Fixed (Match Len)": (curve[lengths.index(match_len)], match_len),
        "Fixed (Match Sects)": (
            (curve[lengths.index(reaching[0])], reaching[0]) if reaching else (math.nan, math.nan)
        ),
    }
    at_median = oracle.envelope_at(curve, lengths, median)
    ablation_ours = oracle.sects(test, ablation_predicted, lengths, target)
    return rows, curve, at_median, (n_train, n_first_two - n_train, n - n_first_two), ablation_ours


@pytest.mark.parametrize("target", [0.5, 0.8])
def test_rows_follow_the_definitions(oracle, case, ridge_pipeline, target):
    _, _, _, sweep, windows = case
    report = protocol_from_sweep(
        sweep, windows, target_recall=target, estimator=ridge_pipeline(), param_grid=None
    )
    n_first_two = int(0.5 * len(sweep.recall))
    test_windows = windows[n_first_two:]
    predicted = report.model.predict(test_windows)
    ablation_predicted = report.ablation_model.predict(test_windows)
    rows, curve, at_median, sizes, ablation_ours = plain_rows(
        oracle, sweep, predicted, ablation_predicted, target
    )
    assert [row.name for row in report.rows] == list(rows)
    for row in report.rows:
        expected_sects, expected_length = rows[row.name]
        np.testing.assert_allclose(row.sects, expected_sects, equal_nan=True)
        np.testing.assert_allclose(row.median_length, expected_length, equal_nan=True)
    np.testing.assert_allclose(report.operating_curve, curve)
    np.testing.assert_allclose(report.curve_at_ours, at_median)
    assert report.above_curve == (rows["Ours"][0] > at_median)
    assert tuple(report.split_sizes.values()) == sizes
    np.testing.assert_array_equal(report.predicted_lengths, predicted)
    np.testing.assert_array_equal(report.query_start, sweep.chunks.query_start[n_first_two:])
    np.testing.assert_array_equal(report.test_recall, sweep.recall[n_first_two:])
    assert report.row("Ours (no feat. sel.)").sects == pytest.approx(ablation_ours)
    assert report.ablation_model.estimator_.named_steps["select"] == "passthrough"


def test_unreachable_target_is_reported_not_a_crash(case, ridge_pipeline):
    _, _, _, sweep, windows = case
    impossible = SweepResult(sweep.recall * 0.5, sweep.lengths, sweep.chunks)
    with pytest.warns(UserWarning, match="no calibration chunk reaches target_recall=0.9"):
        report = protocol_from_sweep(
            impossible,
            windows,
            target_recall=0.9,
            estimator=ridge_pipeline(),
            param_grid=None,
            ablation=False,
        )
    assert all(row.sects == 0 or math.isnan(row.sects) for row in report.rows)
    assert report.ablation is None
    assert any("No test chunk reaches the target" in note for note in report.notes)
    assert "No test chunk reaches the target" in str(report)


def test_paper_protocol_runs_the_whole_chain(case, ridge_pipeline):
    query, reference, ground_truth, sweep, _ = case
    report = paper_protocol(
        query,
        reference,
        ground_truth,
        target_recall=0.7,
        chunk_size=40,
        velocities=(1.0,),
        enhance=None,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
        progress=False,
    )
    assert isinstance(report, ProtocolReport)
    np.testing.assert_array_equal(report.test_recall, sweep.recall[int(0.5 * len(sweep.recall)) :])
    assert report.matching["choice"] is None  # nothing to choose
    assert report.matching["windows"] == "linear"


def test_paper_protocol_chooses_velocities_and_contrast_on_the_calibration_chunks(
    case, ridge_pipeline
):
    query, reference, ground_truth, _, _ = case
    report = paper_protocol(
        query,
        reference,
        ground_truth,
        target_recall=0.7,
        chunk_size=40,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
        progress=False,
    )
    choice = report.matching["choice"]
    settings = [
        (
            None if c["velocities"] is None else tuple(c["velocities"]),
            None if c["speed_range"] is None else tuple(c["speed_range"]),
            c["enhance"],
        )
        for c in choice["candidates"]
    ]
    assert settings == [
        ((1.0,), None, None),
        ((1.0,), None, CONTRAST_RADIUS),
        (VELOCITY_SEARCH, None, None),
        (VELOCITY_SEARCH, None, CONTRAST_RADIUS),
        (None, SPEED_RANGE_SEARCH, None),
        (None, SPEED_RANGE_SEARCH, CONTRAST_RADIUS),
    ]
    # Each candidate's figure: the mean over the lengths of the share of calibration chunks
    # meeting the target, from a sweep of those chunks alone.
    chunks = make_chunks(len(query), size=40, step=5)
    calibration = chunks[: report.split_sizes["train"] + report.split_sizes["valid"]]
    means = []
    for velocities, speed_range, enhance in settings:
        recall = sequence_sweep(
            query,
            reference,
            ground_truth,
            calibration,
            velocities=velocities,
            speed_range=speed_range,
            enhance=enhance,
        ).recall
        means.append(100 * np.mean([(column >= 0.7).mean() for column in recall.T]))
    np.testing.assert_allclose([c["mean_sects"] for c in choice["candidates"]], means)
    # The cheapest wins unless a costlier one beats the best so far by MIN_GAIN points.
    best = 0
    for index in range(1, len(settings)):
        if means[index] > means[best] + MIN_GAIN:
            best = index
    velocities, speed_range, enhance = settings[best]
    sweep = report.sweep
    assert (sweep.speed_range, sweep.enhance) == (speed_range, enhance)
    if speed_range is None:
        assert tuple(report.matching["velocities"]) == tuple(sweep.velocities) == velocities
    else:
        assert tuple(report.matching["speed_range"]) == speed_range
    assert "chosen by the mean Sects % of the fixed lengths" in str(report)
    assert report.to_dict()["matching"]["choice"]["candidates"][0]["mean_sects"] == means[0]


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        (dict(windows="gps"), ValueError, "The 'windows' parameter of paper_protocol must be"),
        (dict(windows="positions"), ValueError, "windows='positions' takes query_xy"),
        (dict(query_xy=np.zeros((5, 2))), ValueError, "and only it does"),
        (dict(velocities="fast"), ValueError, "The 'velocities' parameter of paper_protocol"),
        (dict(velocities=[1.0, 1.0]), ValueError, "velocities must not repeat"),
        (dict(enhance=0), ValueError, "The 'enhance' parameter of paper_protocol .* Got 0"),
        (
            dict(velocities=(1.0,), speed_range=(0.6, 1.6)),
            ValueError,
            "give velocities or speed_range, not both",
        ),
        (dict(speed_range=(1.6, 0.6)), ValueError, "speed_range must have lo < hi"),
        (dict(speed_range=(0.0, 1.6)), ValueError, "speed_range must have lo > 0"),
        (dict(speed_range=(0.6, np.inf)), ValueError, "speed_range must be finite"),
    ],
)
def test_paper_protocol_checks_its_matching_options(case, options, error, match):
    query, reference, ground_truth, _, _ = case
    with pytest.raises(error, match=match):
        paper_protocol(query, reference, ground_truth, target_recall=0.7, **options)


def test_paper_protocol_windows_where_the_route_is(case, ridge_pipeline):
    query, reference, ground_truth, _, _ = case
    n = len(query)
    xy = np.c_[np.arange(n, dtype=float), np.zeros(n)]
    options = dict(
        target_recall=0.7,
        chunk_size=40,
        velocities=(1.0,),
        enhance=None,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
        progress=False,
    )
    by_positions = paper_protocol(
        query, reference, ground_truth, windows="positions", query_xy=xy, reference_xy=xy, **options
    )
    expected = chunks_from_positions(xy, xy, size=40, step=5)
    np.testing.assert_array_equal(
        by_positions.sweep.chunks.reference_start, expected.reference_start
    )
    by_truth = paper_protocol(query, reference, ground_truth, windows="ground-truth", **options)
    expected = chunks_from_ground_truth(
        as_ground_truth(ground_truth, n, len(reference)), size=40, step=5
    )
    np.testing.assert_array_equal(by_truth.sweep.chunks.reference_start, expected.reference_start)
    assert by_truth.matching["windows"] == "ground-truth"
    assert "windows where the ground truth puts the route" in str(by_truth)


@pytest.mark.slow
def test_default_model_is_the_paper_pipeline(case):
    _, _, _, sweep, windows = case
    report = protocol_from_sweep(sweep, windows, target_recall=0.7, ablation=False, random_state=3)
    pipeline = report.model.estimator_
    assert [name for name, _ in pipeline.steps] == ["variation", "select", "scale", "regress"]
    regress = pipeline.named_steps["regress"]
    assert regress.random_state == 3
    # Early stopping watches exactly the validation part of the split.
    sizes = report.split_sizes
    assert regress.validation_fraction == pytest.approx(
        sizes["valid"] / (sizes["train"] + sizes["valid"])
    )


def test_tuning_picks_the_largest_margin_on_blocked_folds(case, ridge_pipeline):
    _, _, _, sweep, windows = case
    grid = {"estimator__regress__alpha": [0.01, 1.0, 100.0]}
    report = protocol_from_sweep(
        sweep, windows, target_recall=0.7, estimator=ridge_pipeline(), param_grid=grid
    )
    candidates = report.tuning["candidates"]
    assert [c["params"]["estimator__regress__alpha"] for c in candidates] == grid[
        "estimator__regress__alpha"
    ]
    best = max(candidates, key=lambda c: c["margin"])["params"]
    assert report.tuning["best_params"] == best
    assert (
        report.model.get_params()["estimator__regress__alpha"] == best["estimator__regress__alpha"]
    )
    assert report.tuning["n_splits"] == 5
    assert "Tuned on the calibration chunks (5 blocked folds" in str(report)
    assert json.loads(report.to_json())["tuning"]["best_params"] == best
    # The margin of a candidate is the mean over folds of Sects% minus the fixed-length curve
    # at its median length, each fold scored on its own recall table.
    n_calibration = int(0.5 * len(sweep.recall))
    X, Y = windows[:n_calibration], sweep.recall[:n_calibration]
    margins = []
    for train, test in BlockedKFold(5, gap=chunk_gap(sweep.chunks)).split(Y):
        model = SeqLengthModulator(
            ridge_pipeline().set_params(regress__alpha=best["estimator__regress__alpha"]),
            target_recall=0.7,
        ).fit(X[train], Y[train])
        margins.append(
            operating_margin_score(
                Y[test], model.predict(X[test]), lengths=sweep.lengths, target_recall=0.7
            )
        )
    assert max(c["margin"] for c in candidates) == pytest.approx(np.mean(margins))


def test_transfer_keeps_the_calibrated_models(case, route, ridge_pipeline):
    _, _, _, sweep, windows = case
    source = protocol_from_sweep(
        sweep, windows, target_recall=0.6, estimator=ridge_pipeline(), param_grid=None
    )
    query, reference = route(1300, seed=1)
    chunks = make_chunks(1300, size=40, step=5)
    other = sequence_sweep(query, reference, ground_truth_from_tolerance(1300), chunks)
    report = transfer_protocol(source, other, chunks.reference_windows(reference), name="0 -> 1")
    assert report.model is source.model and report.fixed_model is source.fixed_model
    test = slice(int(0.5 * len(other.recall)), None)
    expected = source.model.predict(chunks.reference_windows(reference)[test])
    np.testing.assert_array_equal(report.predicted_lengths, expected)
    assert (
        report.row("Fixed (Train Len)").median_length
        == source.row("Fixed (Train Len)").median_length
    )


def test_bad_input(case, ridge_pipeline):
    _, reference, _, sweep, windows = case
    with pytest.raises(
        TypeError, match="The 'sweep' parameter of protocol_from_sweep must be an instance of"
    ):
        protocol_from_sweep(sweep.recall, windows, target_recall=0.5)
    with pytest.raises(ValueError, match="windows has 10 chunks but the sweep has"):
        protocol_from_sweep(sweep, windows[:10], target_recall=0.5)
    with pytest.raises(
        ValueError, match=r"'target_recall' parameter of protocol_from_sweep .* Got 0 "
    ):
        protocol_from_sweep(sweep, windows, target_recall=0)
    no_single = SweepResult(sweep.recall[:, 1:], sweep.lengths[1:], sweep.chunks)
    with pytest.raises(ValueError, match="lengths must start at 1"):
        protocol_from_sweep(no_single, windows, target_recall=0.5)
    few = SweepResult(sweep.recall[:5], sweep.lengths, sweep.chunks[:5])
    with pytest.raises(
        ValueError, match="5 chunks are too few for the train/validation/test split"
    ):
        protocol_from_sweep(few, windows[:5], target_recall=0.5)
    with pytest.raises(TypeError, match="The 'report' parameter of transfer_protocol must be"):
        transfer_protocol(None, sweep, windows)
    with pytest.raises(ValueError, match="reference must be a 2-D array"):
        paper_protocol(None, reference[0], None, target_recall=0.5)


# The query-adaptive and calibrated rows (Definitions: def-query-adaptive, def-coverage).


def plain_per_query_sects(oracle, correct, chosen, lengths, target):
    recall = oracle.per_query_recall(correct, chosen, lengths)
    return 100.0 * sum(r >= target for r in recall) / len(recall)


def test_adaptive_and_calibrated_rows_follow_the_definitions(
    oracle, per_query_case, ridge_pipeline
):
    sweep, windows = per_query_case
    target, coverage = 0.6, 0.7
    report = protocol_from_sweep(
        sweep,
        windows,
        target_recall=target,
        estimator=ridge_pipeline(),
        param_grid=None,
        coverage=coverage,
    )
    names = [row.name for row in report.rows]
    assert names[5:] == [
        "Adaptive (query)",
        "Fixed (calibrated)",
        "Ours (calibrated)",
        "Adaptive (calibrated)",
    ]
    n_first_two = int(0.5 * len(sweep.recall))
    calibration, test = slice(None, n_first_two), slice(n_first_two, None)
    lengths = list(sweep.lengths)
    curve = oracle.operating_curve(sweep.recall[test], lengths, target)
    for name in ("Adaptive (query)", "Adaptive (calibrated)"):
        model = report.models[name]
        assert model.evidence == "sum"  # the protocol's rule: evidence summed over the frames
        chosen = oracle.adaptive_lengths(
            sweep.confidence[test], model.threshold_, lengths, evidence="sum"
        )
        np.testing.assert_array_equal(report.test_lengths[name], chosen)
        row = report.row(name)
        expected = plain_per_query_sects(oracle, sweep.correct[test], chosen, lengths, target)
        assert row.sects == pytest.approx(expected)
        median, mean = oracle.median(chosen.ravel().tolist()), chosen.mean()
        assert (row.median_length, row.mean_length) == pytest.approx((median, mean))
        assert row.margin == pytest.approx(expected - oracle.envelope_at(curve, lengths, median))
        assert row.mean_margin == pytest.approx(expected - oracle.envelope_at(curve, lengths, mean))
    # Fixed (calibrated): the shortest length whose lower bound (at confidence 0.9, blocks
    # of one window's chunks) and worst stretch reach 70 % of the calibration chunks.
    block_size = chunk_gap(sweep.chunks) + 1
    met = np.array(
        [[row[column] >= target for row in sweep.recall[calibration]] for column in range(11)]
    )
    bound = coverage_bound(met, block_size=block_size, confidence_level=0.9)
    worst = worst_stretch(met, block_size)
    reaching = [n for n, b, w in zip(lengths, bound, worst) if min(b, w) >= 100 * coverage]
    assert reaching, "the case should support the coverage"
    assert report.models["Fixed (calibrated)"].length_ == reaching[0]
    fixed = report.row("Fixed (calibrated)")
    assert fixed.sects == pytest.approx(curve[lengths.index(fixed.median_length)])
    # Ours (calibrated): the same model, moved by its offset, chosen on blocked folds.
    calibrated = report.models["Ours (calibrated)"]
    assert calibrated.coverage == coverage and isinstance(calibrated.cv, BlockedKFold)
    assert calibrated.cv.gap == chunk_gap(sweep.chunks[calibration])
    assert (calibrated.confidence_level, calibrated.block_size) == (0.9, block_size)
    ours = oracle.snap(calibrated.estimator_.predict(windows[test]), lengths)
    moved = [lengths[min(max(lengths.index(o) + calibrated.offset_, 0), 10)] for o in ours]
    np.testing.assert_array_equal(report.test_lengths["Ours (calibrated)"], moved)
    # What the coverage summary says, per calibrated method.
    summary = report.coverage
    n_calibration = n_first_two
    assert (summary["asked"], summary["confidence_level"]) == (coverage, 0.9)
    assert (summary["calibration_chunks"], summary["block_size"]) == (n_calibration, block_size)
    assert summary["n_windows"] == pytest.approx(n_calibration / block_size)
    calibration_curve = oracle.operating_curve(sweep.recall[calibration], lengths, target)
    found = summary["methods"]["Fixed (calibrated)"]
    column = lengths.index(fixed.median_length)
    assert found["calibration"] == pytest.approx(calibration_curve[column])
    assert found["bound"] == pytest.approx(bound[column]) and found["supported"]
    assert found["worst_stretch"] == pytest.approx(worst[column])
    assert summary["n_stretches"] == 4
    for name, values in summary["methods"].items():
        assert values["test"] == report.row(name).sects
        forward = values["forward"]
        assert forward["n_steps"] == 3
        assert forward["kept"] == sum(step["kept"] for step in forward["steps"])
        kept_everywhere = forward["kept"] == forward["n_steps"]
        assert values["promised"] == (values["supported"] and kept_everywhere)
    text = str(report)
    assert (
        "Coverage asked: 70 % of chunks, judged at confidence 0.9 by a moving-block bootstrap "
        f"lower bound (blocks of {block_size}) and by the worst of 4 stretches, on "
        f"{n_calibration} calibration chunks"
    ) in text


def test_method_curves_pass_through_the_methods_rows(per_query_case, ridge_pipeline):
    sweep, windows = per_query_case
    report = protocol_from_sweep(
        sweep, windows, target_recall=0.6, estimator=ridge_pipeline(), param_grid=None
    )
    median, sects = report.method_curves["Ours (offset)"]
    ours = report.row("Ours")
    # Offset 0 sits in the middle of the offsets -10 .. 10.
    assert (median[10], sects[10]) == pytest.approx((ours.median_length, ours.sects))
    median, sects = report.method_curves["Adaptive (threshold)"]
    adaptive = report.models["Adaptive (query)"]
    at = list(adaptive.calibration_["thresholds"]).index(adaptive.threshold_)
    row = report.row("Adaptive (query)")
    assert (median[at], sects[at]) == pytest.approx((row.median_length, row.sects))
    data = json.loads(report.to_json())
    assert set(data["method_curves"]) == {"Ours (offset)", "Adaptive (threshold)"}
    assert len(data["test_chunks"]["lengths"]["Adaptive (query)"][0]) == sweep.chunks.query_size


def test_transfer_keeps_the_adaptive_models_where_it_can(case, per_query_case, ridge_pipeline):
    sweep, windows = per_query_case
    source = protocol_from_sweep(
        sweep, windows, target_recall=0.6, estimator=ridge_pipeline(), param_grid=None
    )
    again = transfer_protocol(source, sweep, windows)
    assert again.row("Adaptive (query)") == source.row("Adaptive (query)")
    _, _, _, plain_sweep, _ = case
    without = transfer_protocol(source, plain_sweep, windows)
    assert "Adaptive (query)" not in [row.name for row in without.rows]


@pytest.mark.slow
def test_coverage_is_checked_by_the_protocol(case, ridge_pipeline):
    _, _, _, sweep, windows = case
    with pytest.raises(
        ValueError, match=r"'coverage' parameter of protocol_from_sweep .* or None\. Got 1\.5"
    ):
        protocol_from_sweep(sweep, windows, target_recall=0.5, coverage=1.5)
    with pytest.raises(ValueError, match=r"'confidence_level' parameter .* Got 1 instead"):
        protocol_from_sweep(sweep, windows, target_recall=0.5, coverage=0.8, confidence_level=1)
    with pytest.raises(TypeError, match="'confidence_level' parameter of protocol_from_sweep"):
        protocol_from_sweep(
            sweep, windows, target_recall=0.5, coverage=0.8, confidence_level="high"
        )


@pytest.mark.slow
def test_paper_protocol_calibrates_inside_the_deployed_localizers_windows(
    case, ridge_pipeline, oracle
):
    query, reference, ground_truth, _, _ = case
    n = len(query)
    options = dict(
        target_recall=0.7,
        chunk_size=40,
        lengths=[1, 5, 9],
        velocities=(1.0,),
        enhance=None,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
        progress=False,
    )
    tracked = paper_protocol(query, reference, ground_truth, windows="tracked", **options)
    # The plain-loop tracker over the query traverse, with the grid's longest length and
    # windows of the chunks' reference size; each chunk's window is centred on the median
    # centre of its queries' windows (a global search's: where it matched).
    run = oracle.tracked_run(oracle.cosine(query, reference), 9, 40, 0.5, 2.0)
    centres = [(w[0] + w[1]) // 2 if on else match for match, w, on in run]
    chunks = tracked.sweep.chunks
    assert chunks.reference_size == 40 and len(chunks) == len(make_chunks(n, size=40, step=5))
    for start, first in zip(chunks.reference_start, chunks.query_start):
        centre = int(np.floor(np.median(centres[first : first + 40])))
        assert start == min(max(centre - 20, 0), n - 40)
    assert tracked.matching["windows"] == "tracked"
    assert "the windows the localizer's own track searches" in str(tracked)
    everywhere = paper_protocol(query, reference, ground_truth, windows="global", **options)
    chunks = everywhere.sweep.chunks
    assert chunks.reference_size == n and not chunks.reference_start.any()
    # A global search is harder than the track's windows: single frames show it.
    assert everywhere.sweep.recall[:, 0].mean() < tracked.sweep.recall[:, 0].mean()


def test_deployed_windows_need_the_query_descriptors(case):
    query, reference, ground_truth, _, _ = case
    similarity = np.zeros((len(query), len(reference)), dtype=np.float32)
    with pytest.raises(ValueError, match="windows='tracked' runs the localizer over the query"):
        paper_protocol(
            None,
            reference,
            ground_truth,
            target_recall=0.7,
            windows="tracked",
            similarity=similarity,
        )


def test_blank_frames_are_warned_of_once(case, ridge_pipeline):
    query, reference, truth = case[:3]
    reference = np.array(reference, copy=True)
    reference[10:13] = 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        paper_protocol(
            query, reference, truth, target_recall=0.7, estimator=ridge_pipeline(),
            param_grid=None, ablation=False, lengths=[1, 3], progress=False,
        )  # fmt: skip
    blank = [w for w in caught if "constant (blank)" in str(w.message)]
    assert len(blank) == 1 and "3 reference frames are constant (blank): 10, 11, 12" in str(
        blank[0].message
    )
