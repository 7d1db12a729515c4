import dataclasses
import json
import math

import numpy as np
import pytest

from skvprseq import ProtocolReport, ReportRow, protocol_from_sweep
from skvprseq.evaluation._report import ABLATION_NAME

ARRAYS = (
    "lengths",
    "operating_curve",
    "query_start",
    "predicted_lengths",
    "required_lengths",
    "test_recall",
)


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
    assert report.row("Ours") is report.rows[1]
    assert report.row(ABLATION_NAME) is report.ablation[0]
    assert ABLATION_NAME == "Ours (no feat. sel.)"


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
    given = {name: np.array(fields[name]) for name in ARRAYS}
    copy = ProtocolReport(**(fields | given))
    for name in ARRAYS:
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
