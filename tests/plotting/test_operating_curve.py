import numpy as np
import pytest

pytest.importorskip("matplotlib.pyplot")

from skvprseq.plotting import OperatingCurveDisplay


def test_operating_curve_points_and_shading(artists):
    sects = [20.0, 45.0, 60.0, 70.0]
    display = OperatingCurveDisplay.from_predictions(
        [1, 3, 5, 7], sects, ours=(4, 66.0), others={"Ours (no feat. sel.)": (5, 58.0)}
    )
    np.testing.assert_array_equal(display.curve_.get_xdata(), [1, 3, 5, 7])
    np.testing.assert_array_equal(display.curve_.get_ydata(), sects)
    assert display.ours_.get_xydata().tolist() == [[4.0, 66.0]]
    assert display.ours_.get_marker() == "*"
    other = display.others_["Ours (no feat. sel.)"]
    assert other.get_xydata().tolist() == [[5.0, 58.0]]
    assert other.get_marker() != display.ours_.get_marker()
    assert display.fill_ is not None
    assert artists.legend_texts(display.ax_) == [
        "fixed lengths (operating curve)",
        "above the operating curve",
        "Ours (66.0 % at length 4)",
        "Ours (no feat. sel.) (58.0 % at length 5)",
    ]
    assert display.ax_.get_ylabel() == "Sects % (chunks meeting the target)"
    assert display.ax_.get_xlabel().startswith("sequence length (frames")
    bare = OperatingCurveDisplay.from_predictions([1, 3], [10, 20], ours=(3, 30), shade=False)
    assert bare.fill_ is None and bare.others_ == {}
    assert display.envelope_ is None  # a rising curve is its own envelope


def test_a_curve_that_falls_is_shaded_above_its_running_maximum(artists):
    display = OperatingCurveDisplay.from_predictions([1, 3, 5, 7], [20, 60, 40, 70], ours=(5, 50))
    np.testing.assert_array_equal(display.envelope_.get_ydata(), [20, 60, 60, 70])
    lower = display.fill_.get_paths()[0].vertices
    # The shaded region's lower edge at length 5 is the 60 of length 3, not the curve's 40.
    assert 60.0 in lower[np.isclose(lower[:, 0], 5.0), 1]
    assert "best fixed length no longer (envelope)" in artists.legend_texts(display.ax_)


@pytest.mark.parametrize("ablation", ["nested", "flat"])
def test_operating_curve_from_report(report_stand_in, ablation):
    report = report_stand_in(ablation)
    display = OperatingCurveDisplay.from_report(
        report, baselines=("Fixed (Train Len)", "Fixed (Match Sects)"), others={"Ford 3": (9, 50)}
    )
    np.testing.assert_array_equal(display.curve_.get_ydata(), report.operating_curve)
    assert display.ours_.get_xydata().tolist() == [[7.0, 72.5]]
    # "Fixed (Match Sects)" has no value (NaN) and is left out.
    assert list(display.others_) == ["Ours (no feat. sel.)", "Fixed (Train Len)", "Ford 3"]
    assert display.others_["Ours (no feat. sel.)"].get_xydata().tolist() == [[9.0, 61.0]]
    assert display.others_["Fixed (Train Len)"].get_xydata().tolist() == [[5.0, 55.0]]


def test_operating_curve_from_report_without_ablation(report_stand_in):
    display = OperatingCurveDisplay.from_report(report_stand_in(ablation=None))
    assert list(display.others_) == ["Fixed (Train Len)"]


def test_operating_curve_from_a_real_report(real_report):
    curve = OperatingCurveDisplay.from_report(real_report)
    assert curve.others_["Ours (no feat. sel.)"].get_xydata().tolist() == [[9.0, 61.0]]


@pytest.mark.parametrize(
    ("args", "kwargs", "error", "match"),
    [
        (
            ([1, 3], [10.0]),
            {"ours": (3, 30)},
            ValueError,
            r"fixed_sects must hold one Sects % per length \(2\)",
        ),
        (([1, 3], [10.0, 120.0]), {"ours": (3, 30)}, ValueError, r"percentages in \[0, 100\]"),
        (([1, 3], [10.0, np.nan]), {"ours": (3, 30)}, ValueError, "fixed_sects must be finite"),
        (
            ([3, 1], [10.0, 20.0]),
            {"ours": (3, 30)},
            ValueError,
            "lengths must be strictly increasing",
        ),
        (([1, 3], [10.0, 20.0]), {"ours": (3, 30, 1)}, ValueError, "ours must be a pair"),
        (
            ([1, 3], [10.0, 20.0]),
            {"ours": (3, 130)},
            ValueError,
            r"ours's sects must be a float in the range \[0\.0, 100\.0\], got 130\.0",
        ),
        (
            ([1, 3], [10.0, 20.0]),
            {"ours": (0, 30)},
            ValueError,
            r"ours's median_length must be a finite float in the range \(0\.0, inf\), got 0",
        ),
        (
            ([1, 3], [10.0, 20.0]),
            {"ours": (3, 30), "others": [(3, 30)]},
            TypeError,
            r"The 'others' parameter of OperatingCurveDisplay\.from_predictions must be an "
            r"instance of 'dict' or None",
        ),
        (
            ([1, 3], [10.0, 20.0]),
            {"ours": (3, 30), "others": {"A": 5}},
            ValueError,
            r"others\['A'\] must be a pair",
        ),
    ],
)
def test_operating_curve_rejects_bad_input(args, kwargs, error, match):
    with pytest.raises(error, match=match):
        OperatingCurveDisplay.from_predictions(*args, **kwargs)


def test_operating_curve_draws_method_curves_and_every_fitted_method():
    display = OperatingCurveDisplay.from_predictions(
        [1, 3, 5],
        [10.0, 40.0, 60.0],
        ours=(3, 55.0),
        others={"Adaptive (query)": (1, 50.0)},
        curves={"Adaptive (threshold)": ([1, 1, 3, 5], [10.0, 30.0, 58.0, 62.0])},
    )
    np.testing.assert_array_equal(
        display.curves_["Adaptive (threshold)"].get_xydata(),
        [[1, 10.0], [1, 30.0], [3, 58.0], [5, 62.0]],
    )
    assert display.curves_["Adaptive (threshold)"].get_linestyle() == "--"
    assert display.others_["Adaptive (query)"].get_xydata().tolist() == [[1.0, 50.0]]
    with pytest.raises(ValueError, match="equally many"):
        OperatingCurveDisplay.from_predictions(
            [1, 3], [1.0, 2.0], ours=(1, 1.0), curves={"c": ([1, 3], [1.0])}
        )
    with pytest.raises(ValueError, match=r"Sects % in \[0, 100\]"):
        OperatingCurveDisplay.from_predictions(
            [1, 3], [1.0, 2.0], ours=(1, 1.0), curves={"c": ([1, 3], [1.0, 120.0])}
        )


def test_operating_curve_from_a_protocol_with_adaptive_rows(per_query_report):
    display = OperatingCurveDisplay.from_report(per_query_report)
    assert set(display.curves_) == {"Ours (offset)", "Adaptive (threshold)"}
    row = per_query_report.row("Adaptive (query)")
    assert display.others_["Adaptive (query)"].get_xydata().tolist() == [
        [row.median_length, row.sects]
    ]


def test_operating_curve_draws_the_coverage_promise(per_query_report):
    display = OperatingCurveDisplay.from_report(per_query_report)
    coverage = per_query_report.coverage
    assert list(display.promise_.get_ydata()) == [70.0, 70.0]
    assert display.promise_.get_label() == "coverage asked: 70 % at confidence 0.9"
    assert set(display.bounds_) == set(coverage["methods"])
    for name, found in coverage["methods"].items():
        row = per_query_report.row(name)
        point = [[row.median_length, found["criterion"]]]
        assert display.bounds_[name].get_xydata().tolist() == point
        label = display.bounds_[name].get_label()
        assert label == f"{name}: calibration bound {found['criterion']:.1f} %"
    without = OperatingCurveDisplay.from_predictions([1, 3], [10.0, 40.0], ours=(3, 30.0))
    assert without.promise_ is None and without.bounds_ == {}


@pytest.mark.parametrize(
    "promise, error, match",
    [
        ({"asked": 80.0}, TypeError, "promise must be a dict with 'asked'"),
        (
            {"asked": 180.0, "bounds": {}},
            ValueError,
            r"promise\['asked'\] must be a float in the range \[0\.0, 100\.0\], got 180",
        ),
        ({"asked": 80.0, "bounds": [1]}, TypeError, r"promise\['bounds'\] must be a dict"),
        (
            {"asked": 80.0, "bounds": {"F": (3, 120.0)}},
            ValueError,
            r"\['F'\]'s sects must be a float in",
        ),
    ],
)
def test_operating_curve_rejects_a_bad_promise(promise, error, match):
    with pytest.raises(error, match=match):
        OperatingCurveDisplay.from_predictions(
            [1, 3], [10.0, 40.0], ours=(3, 30.0), promise=promise
        )
