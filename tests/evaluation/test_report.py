import copy
import dataclasses
import json
import math

import numpy as np
import pytest

from skvprseq import (
    FixedSeqLength,
    ProtocolReport,
    ReportRow,
    ground_truth_from_tolerance,
    make_chunks,
    protocol_from_sweep,
    sequence_sweep,
)
from skvprseq.engine._sweep import SweepResult
from skvprseq.evaluation._methods import ABLATION, FIXED_MATCH_SECTS, OURS
from skvprseq.evaluation._report import ReportRows, _coverage_notes, how_it_fared, recommend
from skvprseq.evaluation._route import Route
from skvprseq.evaluation._splits import PAPER_FRACTIONS, paper_split

# The arrays a report is given, and those it derives from them.
GIVEN = ("lengths", "operating_curve", "query_start", "test_recall")
ARRAYS = (*GIVEN, "predicted_lengths", "required_lengths")


@pytest.fixture(scope="module")
def report(case, ridge_pipeline):
    _, _, _, sweep, windows = case
    return protocol_from_sweep(
        sweep,
        windows,
        target_recall=0.6,
        estimator=ridge_pipeline(),
        param_grid=None,
        name="random walk",
    )


def test_report_renders_as_text_markdown_and_json(case, report, tmp_path):
    sweep = case[3]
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


def test_rows_are_found_by_name_in_the_table_and_the_ablation(report):
    assert report.row("Ours") is report.rows[1] is report.rows[OURS] is report.rows["Ours"]
    assert report.row(ABLATION) is report.ablation[0] is report.ablation[ABLATION]
    assert ABLATION == "Ours (no feat. sel.)"
    assert report.rows.names == tuple(row.name for row in report.rows)
    assert FIXED_MATCH_SECTS in report.rows and "Nope" not in report.rows
    assert report.rows[1] in report.rows and report.rows[1:3] == (report.rows[1], report.rows[2])
    with pytest.raises(KeyError, match=r"no row named 'Nope'; rows are \['No Seq', 'Ours'"):
        report.rows["Nope"]


def test_rows_keep_the_tuple_behaviour():
    rows = ReportRows([ReportRow("No Seq", 10.0, 1), ReportRow("Ours", 60.0, 5)])
    assert isinstance(rows, tuple) and len(rows) == 2 and rows == tuple(rows)
    assert [row.name for row in rows] == ["No Seq", "Ours"] and rows[-1].sects == 60.0
    assert ReportRows() == () and "Ours" not in ReportRows()


def test_derived_values_follow_from_the_fields(oracle, report):
    ours = report.rows[OURS]
    curve = list(report.operating_curve)
    at_ours = oracle.envelope_at(curve, list(report.lengths), ours.median_length)
    assert report.curve_at_ours == pytest.approx(at_ours, abs=1e-12)
    assert report.above_curve == (ours.sects > at_ours)
    expected = oracle.required_lengths(report.test_recall, list(report.lengths), 0.6)
    np.testing.assert_array_equal(report.required_lengths, expected)
    assert report.model is report.models["Ours"]
    assert report.fixed_model is report.models["Fixed (Train Len)"]
    assert report.ablation_model is report.models[ABLATION]
    assert report.predicted_lengths is report.test_lengths["Ours"]


@pytest.mark.parametrize("name", ARRAYS)
def test_report_arrays_are_read_only(report, name):
    array = getattr(report, name)
    assert isinstance(array, np.ndarray) and not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        array[0] = 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(report, name, array.copy())


def test_a_report_keeps_copies_of_the_arrays_it_is_given(report):
    fields = {field.name: getattr(report, field.name) for field in dataclasses.fields(report)}
    given = {name: np.array(fields[name]) for name in GIVEN}
    copy = ProtocolReport(**(fields | given))
    for name in GIVEN:
        assert given[name].flags.writeable
        given[name][0] = 0
        np.testing.assert_array_equal(getattr(copy, name), getattr(report, name))


def test_missing_numbers_are_null_in_json():
    row = ReportRow("Fixed (Match Sects)", math.nan, math.nan)
    as_dict = row.to_dict()
    assert (as_dict["name"], as_dict["sects"], as_dict["median_length"]) == (
        "Fixed (Match Sects)",
        None,
        None,
    )
    assert json.loads(json.dumps(as_dict))["sects"] is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        row.sects = 1.0


# The recommendation of evaluate --save-models.

DEPLOYABLE = [
    "Fixed (Train Len)",
    "Ours",
    "Adaptive (query)",
    "Fixed (calibrated)",
    "Ours (calibrated)",
    "Adaptive (calibrated)",
]


def with_margins(report, margins, coverage=None, mean_margins=None):
    """``report`` with rows of the given margins (points above the fixed-length curve) at
    their median length and, one point more unless given, at their mean length 6."""
    mean_margins = mean_margins or {}
    rows = [ReportRow("No Seq", 10.0, 1, margin=0.0)]
    rows += [
        ReportRow(
            name,
            50.0 + margin,
            5,
            mean_length=6.0,
            margin=margin,
            mean_margin=mean_margins.get(name, margin + 1),
        )
        for name, margin in margins.items()
    ]
    # The recommendation reads the calibration part's rows only.
    return dataclasses.replace(report, calibration_rows=ReportRows(rows), coverage=coverage)


MARGINS = dict(zip(DEPLOYABLE, [0.0, 4.0, 6.0, 0.0, 2.5, -1.0]))


@pytest.mark.parametrize(
    "coverage",
    [None, {"asked": 0.8, "methods": {"Fixed (calibrated)": {"calibration": 85.0}}}],
    ids=["no coverage", "coverage without promises"],
)
def test_the_largest_margin_above_the_fixed_lengths_is_recommended(report, coverage):
    method, reason = recommend(with_margins(report, MARGINS, coverage), DEPLOYABLE)
    assert method == "Adaptive (query)"
    assert reason == (
        "it lies furthest above the fixed-length curve on the calibration part (+6.0 points "
        "at least, at its median and at its mean length; 56.0 % of calibration chunks meet the "
        "target, median length 5, mean 6.0)"
    )


def test_a_margin_counts_at_the_mean_length_too(report):
    # Per-query lengths are skewed: far above the curve at the median, below it at the mean.
    skewed = with_margins(report, MARGINS, mean_margins={"Adaptive (query)": -2.0})
    method, reason = recommend(skewed, DEPLOYABLE)
    assert method == "Ours" and "(+4.0 points at least" in reason


def test_only_methods_whose_coverage_promise_held_compete(report):
    promised = {"Fixed (calibrated)": True, "Ours (calibrated)": True}
    coverage = {
        "asked": 0.8,
        "methods": {
            name: {"calibration": 90.0, "promised": promised.get(name, False)}
            for name in ("Fixed (calibrated)", "Ours (calibrated)", "Adaptive (calibrated)")
        },
    }
    method, reason = recommend(with_margins(report, MARGINS, coverage), DEPLOYABLE)
    # Adaptive (query) lies further above the curve, but promised nothing.
    assert method == "Ours (calibrated)"
    assert reason.startswith("its coverage promise (80 % of chunks) held on the calibration")
    assert "of the methods whose promise held it lies furthest above" in reason
    assert reason.endswith(
        "(+2.5 points at least, at its median and at its mean length; 52.5 % of calibration "
        "chunks meet the target)"
    )
    for found in coverage["methods"].values():
        found["promised"] = False
    method, reason = recommend(with_margins(report, MARGINS, coverage), DEPLOYABLE)
    assert method == "Adaptive (query)"
    assert reason.startswith("no method's coverage promise held on the calibration part; it lies")


def test_a_fixed_length_is_recommended_when_no_learned_rule_beats_it(report):
    margins = dict(zip(DEPLOYABLE[:3], [0.0, -3.0, math.nan]))
    method, reason = recommend(with_margins(report, margins), DEPLOYABLE[:3])
    assert method == "Fixed (Train Len)"
    assert "no learned rule lies above the fixed-length curve" in reason
    assert "the fixed length chosen there (5)" in reason
    # Ties go to the earlier method: the simplest first.
    tied = dict(zip(DEPLOYABLE[:2], [0.0, 0.0]))
    assert recommend(with_margins(report, tied), DEPLOYABLE[:2])[0] == "Fixed (Train Len)"
    with pytest.raises(ValueError, match="methods must name at least one row"):
        recommend(report, [])


def test_the_coverage_notes_leave_the_summary_as_they_found_it(case, ridge_pipeline):
    # The report is built from the protocol's results by functions that only return.
    _, _, _, sweep, windows = case
    report = protocol_from_sweep(
        sweep,
        windows,
        target_recall=0.6,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
        coverage=0.99,
    )
    summary = copy.deepcopy(report.coverage)
    notes = _coverage_notes(summary, Route.split(sweep, windows, PAPER_FRACTIONS), 0.6)
    assert summary == report.coverage
    assert notes and set(notes) <= set(report.notes)
    assert any("cannot be promised" in note for note in notes)


def perturbed_test_part(sweep, windows, seed):
    """The sweep and windows with every test chunk's recall and windows replaced by noise."""
    n_chunks = len(sweep.recall)
    test = slice(n_chunks - len(paper_split(n_chunks)[2]), None)
    rng = np.random.default_rng(seed)
    recall = np.array(sweep.recall)
    recall[test] = rng.random(recall[test].shape)
    windows = np.array(windows)
    windows[test] = rng.random(windows[test].shape).astype(windows.dtype)
    return SweepResult(recall, sweep.lengths, sweep.chunks), windows


def test_the_recommendation_never_reads_the_test_part(case, ridge_pipeline):
    # A robot deploying the rule has no test part: changing it changes how the choice fared,
    # never the choice or its reason.
    _, _, _, sweep, windows = case
    options = dict(
        target_recall=0.6, param_grid=None, ablation=False, coverage=0.7, confidence_level=0.9
    )
    methods = ["Fixed (Train Len)", "Ours", "Fixed (calibrated)", "Ours (calibrated)"]
    report = protocol_from_sweep(sweep, windows, estimator=ridge_pipeline(), **options)
    chosen = recommend(report, methods)
    for seed in (0, 1):
        other = protocol_from_sweep(
            *perturbed_test_part(sweep, windows, seed), estimator=ridge_pipeline(), **options
        )
        assert other.rows["Ours"].sects != report.rows["Ours"].sects  # the test part changed
        assert other.calibration_rows == report.calibration_rows
        assert recommend(other, methods) == chosen
    method = chosen[0]
    assert "calibration part" in chosen[1] and "test" not in chosen[1]
    fared = how_it_fared(report, method)
    assert fared.startswith(f"{report.rows[method].sects:.1f} % of test chunks meet the target")


def test_the_calibration_rows_follow_the_definitions(oracle, case, ridge_pipeline):
    _, _, _, sweep, windows = case
    report = protocol_from_sweep(
        sweep, windows, target_recall=0.6, estimator=ridge_pipeline(), param_grid=None
    )
    n_calibration = report.split_sizes["train"] + report.split_sizes["valid"]
    recall = sweep.recall[:n_calibration]
    lengths = list(sweep.lengths)
    curve = oracle.operating_curve(recall, lengths, 0.6)
    ours = oracle.snap(report.model.estimator_.predict(windows[:n_calibration]), lengths)
    row = report.calibration_rows["Ours"]
    expected = oracle.sects(recall, ours, lengths, 0.6)
    assert row.sects == pytest.approx(expected)
    median = oracle.median(list(ours))
    assert row.margin == pytest.approx(expected - oracle.envelope_at(curve, lengths, median))
    fixed = report.calibration_rows["Fixed (Train Len)"]
    assert fixed.sects == pytest.approx(curve[lengths.index(report.fixed_model.length_)])
    assert report.to_dict()["calibration_rows"][1]["name"] == "Ours"


def test_a_calibration_part_of_three_windows_declines_naming_the_numbers(route, ridge_pipeline):
    # A 200-frame walk in chunks of 25 every 2: 88 chunks, 44 to calibrate on, blocks of 13.
    query, reference = route(200, seed=3)
    chunks = make_chunks(200, size=25, step=2)
    truth = ground_truth_from_tolerance(200, tolerance=2)
    sweep = sequence_sweep(query, reference, truth, chunks, per_query=True, progress=False)
    report = protocol_from_sweep(
        sweep,
        chunks.reference_windows(reference),
        target_recall=0.5,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
        coverage=0.8,
    )
    summary = report.coverage
    assert (summary["calibration_chunks"], summary["block_size"], summary["n_stretches"]) == (
        44,
        13,
        1,
    )
    assert summary["shortfall"] == {
        "n_windows": pytest.approx(44 / 13),
        "n_stretches": 1,
        "min_windows": 8,
        "min_stretches": 4,
        "chunks_needed": 104,
        "more_chunks": 60,
        "more_route_chunks": 120,
        "more_frames": 240,
    }
    for found in summary["methods"].values():
        assert not found["supported"] and not found["promised"]
        assert found["worst_stretch"] is None and found["forward"] is None
    note = (
        "No coverage promise at confidence 0.9: the 44 calibration chunks hold about 3.4 "
        "independent windows in 1 stretch, and a promise needs at least 8 windows in 4 "
        "stretches (104 calibration chunks: 60 more); about 120 more chunks of route (240 more "
        "frames) would give the calibration part enough."
    )
    assert any(n.startswith(note) for n in report.notes)
    text = str(report)
    assert "by one stretch, so no worst-stretch check" in text
    assert "no worst stretch" in text and "which counts as not kept" in text
    json.loads(report.to_json())  # no NaN in the JSON


def test_every_chunk_passing_on_two_windows_promises_nothing():
    # With every chunk passing, the bound is 100 % at any confidence: the windows decide.
    Y = np.ones((30, 11))
    fixed = FixedSeqLength(coverage=1.0, confidence_level=0.999999, block_size=15)
    with pytest.warns(UserWarning, match=r"30 calibration chunks hold about 2\.0 independent"):
        fixed.fit(np.zeros((30, 1)), Y)
    record = fixed.coverage_
    assert record["bound"][0] == 100.0 and not record["supported"]
    assert not record["enough_data"] and record["more_chunks"] == 120 - 30
    enough = FixedSeqLength(coverage=1.0, confidence_level=0.999999, block_size=15)
    enough.fit(np.zeros((120, 1)), np.ones((120, 11)))
    assert enough.coverage_["supported"] and enough.coverage_["enough_data"]
