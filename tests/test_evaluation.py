import json
import math

import numpy as np
import pytest
from sklearn.linear_model import Ridge
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from skvprseq import (
    AMIFeatureSelector,
    AppearanceVariation,
    ProtocolReport,
    SweepResult,
    ground_truth_from_tolerance,
    make_chunks,
    paper_protocol,
    protocol_from_sweep,
    sequence_sweep,
    transfer_protocol,
)


def route(n_frames, seed, n_features=48):
    """A random-walk route whose rate of change varies; the query is a noisy copy."""
    rng = np.random.default_rng(seed)
    rate = np.repeat(rng.uniform(0.05, 1.0, size=n_frames // 100 + 1), 100)[:n_frames]
    steps = rng.normal(size=(n_frames, n_features)) * rate[:, None]
    reference = np.maximum(np.cumsum(steps, axis=0), 0).astype(np.float32) + 0.05
    query = reference + rng.normal(scale=1.0, size=reference.shape).astype(np.float32)
    return query.astype(np.float32), reference


def ridge_pipeline():
    return Pipeline(
        [
            ("variation", AppearanceVariation()),
            ("select", AMIFeatureSelector(alpha=0.02)),
            ("scale", StandardScaler()),
            ("regress", Ridge()),
        ]
    )


@pytest.fixture(scope="module")
def case():
    query, reference = route(1300, seed=0)
    chunks = make_chunks(1300, size=40, step=5)
    ground_truth = ground_truth_from_tolerance(1300, tolerance=2)
    sweep = sequence_sweep(query, reference, ground_truth, chunks, progress=False)
    return query, reference, ground_truth, sweep, chunks.reference_windows(reference)


def plain_rows(report, sweep, predicted, ablation_predicted, target):
    """The table's numbers straight from the definitions of DESIGN section 6."""
    n = len(sweep.recall)
    n_train, n_first_two = int(0.3 * n), int(0.5 * n)
    calibration, test = sweep.recall[:n_first_two], sweep.recall[n_first_two:]
    lengths = list(sweep.lengths)

    def sects_at(column):
        return 100 * np.mean([row[column] >= target for row in test])

    curve = [sects_at(c) for c in range(len(lengths))]
    ours = 100 * np.mean([test[i, lengths.index(p)] >= target for i, p in enumerate(predicted)])
    median = float(np.median(predicted))
    means = calibration.mean(axis=0)
    meeting = [length for length, m in zip(lengths, means) if m >= target]
    train_len = meeting[0] if meeting else lengths[int(np.argmax(means))]

    def match_len(value):
        best = min(abs(length - value) for length in lengths)
        return max(length for length in lengths if abs(length - value) == best)

    reaching = [length for length, s in zip(lengths, curve) if s >= ours]
    rows = {
        "No Seq": (curve[0], 1),
        "Ours": (ours, median),
        "Fixed (Train Len)": (curve[lengths.index(train_len)], train_len),
        "Fixed (Match Len)": (curve[lengths.index(match_len(median))], match_len(median)),
        "Fixed (Match Sects)": (
            (curve[lengths.index(reaching[0])], reaching[0]) if reaching else (math.nan, math.nan)
        ),
    }
    # Linear interpolation of the curve at the median, by hand.
    upper = next(i for i, length in enumerate(lengths) if length >= median)
    if lengths[upper] == median:
        at_median = curve[upper]
    else:
        x0, x1 = lengths[upper - 1], lengths[upper]
        at_median = curve[upper - 1] + (curve[upper] - curve[upper - 1]) * (median - x0) / (x1 - x0)
    ablation_ours = 100 * np.mean(
        [test[i, lengths.index(p)] >= target for i, p in enumerate(ablation_predicted)]
    )
    return rows, curve, at_median, (n_train, n_first_two - n_train, n - n_first_two), ablation_ours


@pytest.mark.parametrize("target", [0.5, 0.8])
def test_rows_follow_the_definitions(case, target):
    _, _, _, sweep, windows = case
    report = protocol_from_sweep(
        sweep, windows, target_recall=target, estimator=ridge_pipeline(), param_grid=None
    )
    n_first_two = int(0.5 * len(sweep.recall))
    test_windows = windows[n_first_two:]
    predicted = report.model.predict(test_windows)
    ablation_predicted = report.ablation_model.predict(test_windows)
    rows, curve, at_median, sizes, ablation_ours = plain_rows(
        report, sweep, predicted, ablation_predicted, target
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


def test_report_renders_as_text_markdown_and_json(case, tmp_path):
    _, _, _, sweep, windows = case
    report = protocol_from_sweep(
        sweep,
        windows,
        target_recall=0.6,
        estimator=ridge_pipeline(),
        param_grid=None,
        name="random walk",
    )
    text = str(report)
    for name in ("No Seq", "Ours", "Fixed (Train Len)", "Fixed (Match Len)", "Fixed (Match Sects)"):
        assert f"\n{name} " in text
    assert "Ours (no feat. sel.)" in text and "operating curve" in text
    markdown = report.to_markdown()
    assert "| Ours |" in markdown and markdown.startswith("## random walk")
    path = tmp_path / "report.json"
    loaded = json.loads(report.to_json(path))
    assert json.loads(path.read_text()) == loaded
    assert [row["name"] for row in loaded["rows"]][1] == "Ours"
    assert loaded["rows"][1]["sects"] == pytest.approx(report.row("Ours").sects)
    assert loaded["lengths"] == sweep.lengths.tolist()
    assert len(loaded["test_chunks"]["predicted_length"]) == report.split_sizes["test"]
    with pytest.raises(KeyError, match="no row named 'Nope'"):
        report.row("Nope")


def test_unreachable_target_is_reported_not_a_crash(case):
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


def test_paper_protocol_runs_the_whole_chain(case):
    query, reference, ground_truth, sweep, _ = case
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
    assert isinstance(report, ProtocolReport)
    np.testing.assert_array_equal(report.test_recall, sweep.recall[int(0.5 * len(sweep.recall)) :])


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


def test_tuning_picks_the_largest_margin_on_blocked_folds(case):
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
    from skvprseq import BlockedKFold, SeqLengthModulator, chunk_gap, operating_margin_score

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


def test_transfer_keeps_the_calibrated_models(case):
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


def test_bad_input(case):
    _, reference, _, sweep, windows = case
    with pytest.raises(TypeError, match="sweep must be a SweepResult"):
        protocol_from_sweep(sweep.recall, windows, target_recall=0.5)
    with pytest.raises(ValueError, match="windows has 10 chunks but the sweep has"):
        protocol_from_sweep(sweep, windows[:10], target_recall=0.5)
    with pytest.raises(ValueError, match=r"target_recall must be in \(0, 1\]"):
        protocol_from_sweep(sweep, windows, target_recall=0)
    no_single = SweepResult(sweep.recall[:, 1:], sweep.lengths[1:], sweep.chunks)
    with pytest.raises(ValueError, match="lengths must start at 1"):
        protocol_from_sweep(no_single, windows, target_recall=0.5)
    few = SweepResult(sweep.recall[:5], sweep.lengths, sweep.chunks[:5])
    with pytest.raises(
        ValueError, match="5 chunks are too few for the train/validation/test split"
    ):
        protocol_from_sweep(few, windows[:5], target_recall=0.5)
    with pytest.raises(TypeError, match="report must be a ProtocolReport"):
        transfer_protocol(None, sweep, windows)
    with pytest.raises(ValueError, match="reference must be a 2-D array"):
        paper_protocol(None, reference[0], None, target_recall=0.5)
