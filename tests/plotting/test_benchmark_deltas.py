import math
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib.pyplot")

from matplotlib.colors import to_rgba

from skvprseq.evaluation import BenchmarkResult, PairResult
from skvprseq.plotting import BenchmarkDeltaDisplay


def pair(name, ours, match_len, match_sects):
    rows = [
        {"name": "Ours", "sects": ours[0], "median_length": ours[1]},
        {"name": "Fixed (Match Len)", "sects": match_len, "median_length": ours[1]},
        {"name": "Fixed (Match Sects)", "sects": None, "median_length": match_sects},
    ]
    report = {"rows": rows, "target_recall": 0.5, "above_curve": True}
    return PairResult(name, "", 0.0, report, "", "")


def test_bars_are_ours_minus_the_matching_fixed_length():
    result = BenchmarkResult(
        (pair("RC Dusk", (72.3, 11), 60.0, 15), pair("Ford 3", (51.3, 13), 55.0, None))
    )
    sects = BenchmarkDeltaDisplay.from_benchmark(result)
    assert [bar.get_height() for bar in sects.bars_] == pytest.approx([12.3, -3.7])
    gain, loss = to_rgba("tab:green"), to_rgba("tab:red")
    assert [bar.get_facecolor() for bar in sects.bars_] == [gain, loss]
    ticks = [tick.get_text() for tick in sects.ax_.get_xticklabels()]
    assert ticks == ["1. RC Dusk", "2. Ford 3"]
    assert sects.ax_.get_ylabel().startswith("Ours - Fixed (Match Len)")
    length = BenchmarkDeltaDisplay.from_benchmark(result, kind="length")
    assert length.bars_[0].get_height() == 4 and length.bars_[1].get_height() == 0
    assert math.isnan(length.deltas[1])
    assert [text.get_text() for text in length.values_] == ["+4", "none"]
    assert [text.get_text() for text in sects.values_] == ["+12.3", "-3.7"]
    assert sects.zeros_ is None
    # Each kind has a title saying what its bars are, unless given one.
    assert sects.ax_.get_title() == "Sects % gained by Ours, per pair (Fig. 4 top)"
    assert length.ax_.get_title() == "Frames saved by Ours, per pair (Fig. 4 bottom)"
    named = BenchmarkDeltaDisplay.from_benchmark(result, name="Table II pairs")
    assert named.ax_.get_title() == "Table II pairs"


def test_a_zero_delta_is_a_marker_and_a_value():
    display = BenchmarkDeltaDisplay.from_predictions(
        ["a", "b", "c", "d"], [2.0, 0.0, np.nan, -0.0], kind="length"
    )
    assert [text.get_text() for text in display.values_] == ["+2", "0", "none", "0"]
    # The zeros (b and d) have a marker on the axis; the missing one (c) has none.
    np.testing.assert_array_equal(display.zeros_.get_xdata(), [2, 4])
    np.testing.assert_array_equal(display.zeros_.get_ydata(), [0, 0])
    colours = [bar.get_facecolor() for bar in display.bars_]
    assert colours[1] == colours[3] == to_rgba("tab:gray") != colours[0]
    # The labels sit at the bars' ends: above a gain, on the axis for a zero.
    assert [text.xy for text in display.values_] == [(1, 2.0), (2, 0.0), (3, 0.0), (4, 0.0)]


@pytest.mark.parametrize(
    ("names", "deltas", "kwargs", "error", "match"),
    [
        (
            ["a"],
            [1.0],
            {"kind": "len"},
            ValueError,
            r"The 'kind' parameter of BenchmarkDeltaDisplay\.from_predictions must be a str "
            r"among .* Got 'len' instead",
        ),
        (
            "ab",
            [1.0, 2.0],
            {},
            TypeError,
            r"The 'names' parameter of BenchmarkDeltaDisplay\.from_predictions must be an "
            r"array-like\. Got 'ab'",
        ),
        (["a", 1], [1.0, 2.0], {}, TypeError, "names must be a sequence of strings"),
        (["a", "b"], [1.0], {}, ValueError, r"one value per pair \(2\), got shape \(1,\)"),
        ([], [], {}, ValueError, "one value per pair"),
        (["a"], [np.inf], {}, ValueError, "deltas must be finite"),
    ],
)
def test_bad_input_is_named(names, deltas, kwargs, error, match):
    with pytest.raises(error, match=match):
        BenchmarkDeltaDisplay.from_predictions(names, deltas, **kwargs)


def test_from_benchmark_needs_a_benchmark_result():
    with pytest.raises(
        TypeError,
        match=r"The 'result' parameter of BenchmarkDeltaDisplay\.from_benchmark must be a "
        r"BenchmarkResult \(an object with names and deltas\)\. Got namespace\(\)",
    ):
        BenchmarkDeltaDisplay.from_benchmark(SimpleNamespace())
