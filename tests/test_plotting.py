import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from skvprseq import (
    AMIFeatureSelector,
    AppearanceVariation,
    FixedSeqLength,
    SeqLengthModulator,
    SweepResult,
    make_chunks,
)

plt = pytest.importorskip("matplotlib.pyplot")
from matplotlib.colors import to_rgba  # noqa: E402

from skvprseq.plotting import (  # noqa: E402
    AMIScoresDisplay,
    LengthProfileDisplay,
    OperatingCurveDisplay,
    RecallSweepDisplay,
    RequiredLengthDisplay,
)

LENGTHS = np.arange(1, 22, 2)


def plain_required_lengths(recall, lengths, target):
    """The paper's label rule, one chunk at a time."""
    required = []
    for row in recall:
        meeting = [length for length, value in zip(lengths, row) if value >= target]
        if meeting:
            required.append(meeting[0])
        else:
            best = max(row)
            required.append(next(L for L, v in zip(lengths, row) if v == best))
    return np.array(required)


def heights(bars):
    # PolyCollection rectangles run (left, 0), (left, h), (right, h), (right, 0).
    return np.array([path.vertices[1, 1] for path in bars.get_paths()])


def centres(bars):
    return np.array([path.vertices[:4, 0].mean() for path in bars.get_paths()])


def legend_texts(ax):
    return [text.get_text() for text in ax.get_legend().get_texts()]


@pytest.fixture
def recall():
    rng = np.random.default_rng(0)
    return np.sort(rng.random((30, len(LENGTHS))), axis=1)


@pytest.fixture
def sweep(recall):
    chunks = make_chunks(30 * 5 + 70, size=75, step=5)
    return SweepResult(recall, LENGTHS, chunks)


@pytest.fixture
def windows_and_table():
    """Chunk windows whose spread drives the recall, so that a selector finds signal."""
    rng = np.random.default_rng(1)
    scale = rng.uniform(0.2, 2.0, size=60)
    windows = rng.standard_normal((60, 12, 5)) * scale[:, None, None]
    windows[:, :, 3:] = rng.standard_normal((60, 12, 2))
    Y = np.clip(np.sort(rng.random((60, len(LENGTHS))), axis=1) * (1.2 - scale[:, None] / 2), 0, 1)
    return windows, Y


def report_stand_in(ablation="nested"):
    rows = {
        "Ours": SimpleNamespace(sects=72.5, median_length=7.0),
        "No Seq": SimpleNamespace(sects=20.0, median_length=1.0),
        "Fixed (Train Len)": SimpleNamespace(sects=55.0, median_length=5.0),
        "Fixed (Match Len)": SimpleNamespace(sects=60.0, median_length=7.0),
        "Fixed (Match Sects)": SimpleNamespace(sects=np.nan, median_length=np.nan),
    }
    ablation_rows = {"Ours (no feat. sel.)": SimpleNamespace(sects=61.0, median_length=9.0)}
    if ablation == "nested":
        ablation = SimpleNamespace(row=ablation_rows.__getitem__)
    elif ablation == "flat":
        rows.update(ablation_rows)
        ablation = (ablation_rows["Ours (no feat. sel.)"],)
    rng = np.random.default_rng(2)
    test_recall = np.sort(rng.random((12, len(LENGTHS))), axis=1)
    return SimpleNamespace(
        lengths=LENGTHS,
        operating_curve=np.linspace(10.0, 80.0, len(LENGTHS)),
        row=rows.__getitem__,
        ablation=ablation,
        predicted_lengths=rng.choice(LENGTHS, 12),
        test_recall=test_recall,
        target_recall=0.5,
        query_start=np.arange(100, 160, 5),
        required_lengths=plain_required_lengths(test_recall, LENGTHS, 0.5),
    )


# RecallSweepDisplay


def test_recall_sweep_draws_every_chunk_the_mean_and_the_target(recall):
    display = RecallSweepDisplay.from_predictions(recall, LENGTHS, target_recall=0.6)
    segments = display.lines_.get_segments()
    assert len(segments) == len(recall)
    for segment, row in zip(segments, recall):
        np.testing.assert_array_equal(segment[:, 0], LENGTHS)
        np.testing.assert_array_equal(segment[:, 1], row)
    mean = [sum(row[j] for row in recall) / len(recall) for j in range(len(LENGTHS))]
    np.testing.assert_allclose(display.mean_line_.get_ydata(), mean)
    assert display.mean_line_.get_linewidth() > display.lines_.get_linewidth()[0]
    assert list(display.target_line_.get_ydata()) == [0.6, 0.6]
    assert display.target_line_.get_linestyle() == ":"
    assert to_rgba(display.target_line_.get_color()) == to_rgba("black")
    # Coloured by the length each chunk needs.
    np.testing.assert_array_equal(
        display.lines_.get_array(), plain_required_lengths(recall, LENGTHS, 0.6)
    )
    assert display.colorbar_.ax.get_ylabel() == "required sequence length (frames)"
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), LENGTHS)
    assert display.ax_.get_xlabel() == "sequence length (frames)"
    assert display.ax_.get_ylabel() == "Recall@1"
    assert display.ax_.get_title() == ""
    assert legend_texts(display.ax_) == [
        "chunks (30 of 30 shown)",
        "mean recall",
        "target Recall@1 = 0.6",
    ]


def test_recall_sweep_from_sweep_colours_by_position_without_a_target(sweep):
    display = RecallSweepDisplay.from_sweep(sweep)
    assert display.target_line_ is None
    np.testing.assert_array_equal(display.lines_.get_array(), sweep.chunks.query_start)
    assert display.colorbar_.ax.get_ylabel() == "chunk (query frame of window start)"
    forced = RecallSweepDisplay.from_sweep(sweep, target_recall=0.5, color_by="position")
    np.testing.assert_array_equal(forced.lines_.get_array(), sweep.chunks.query_start)


def test_recall_sweep_subsamples_lines_but_not_the_mean():
    rng = np.random.default_rng(3)
    recall = rng.random((2001, 4))
    display = RecallSweepDisplay.from_predictions(recall, [1, 2, 3, 4], max_lines=100)
    assert len(display.lines_.get_segments()) == 100
    assert display.shown_[0] == 0 and display.shown_[-1] == 2000
    assert np.all(np.diff(display.shown_) >= 19)
    np.testing.assert_allclose(display.mean_line_.get_ydata(), recall.mean(axis=0))
    assert "100 of 2001 shown" in legend_texts(display.ax_)[0]
    everything = RecallSweepDisplay.from_predictions(recall, [1, 2, 3, 4], max_lines=None)
    assert len(everything.lines_.get_segments()) == 2001


def test_recall_sweep_passes_style_keywords_to_the_chunk_lines(recall):
    display = RecallSweepDisplay.from_predictions(recall, LENGTHS, lw=2.5, alpha=0.9)
    assert display.lines_.get_linewidth()[0] == 2.5
    assert display.lines_.get_alpha() == 0.9


@pytest.mark.parametrize(
    ("recall", "lengths", "kwargs", "error", "match"),
    [
        (np.full((3, 2), np.nan), [1, 3], {}, ValueError, "recall must be finite"),
        (np.zeros((3, 4)), [1, 3], {}, ValueError, "recall must be a recall table"),
        (
            np.full((3, 2), 1.5),
            [1, 3],
            {},
            ValueError,
            r"recall must hold recall values in \[0, 1\]",
        ),
        (np.zeros((0, 2)), [1, 3], {}, ValueError, "at least one chunk"),
        (np.zeros((3, 2)), [3, 1], {}, ValueError, "lengths must be strictly increasing"),
        (np.zeros((3, 2)), [1, 3], {"target_recall": 1.5}, ValueError, "target_recall must be"),
        (np.zeros((3, 2)), [1, 3], {"positions": [0, 5]}, ValueError, "positions must hold one"),
        (np.zeros((3, 2)), [1, 3], {"color_by": "length"}, ValueError, "color_by must be"),
        (np.zeros((3, 2)), [1, 3], {"color_by": "required_length"}, ValueError, "needs a target"),
        (np.zeros((3, 2)), [1, 3], {"max_lines": 0}, ValueError, "max_lines must be >= 1"),
        (np.zeros((3, 2)), [1, 3], {"max_lines": 2.5}, TypeError, "max_lines must be an integer"),
        ([["a", "b"]], [1, 3], {}, TypeError, "recall must hold real numbers"),
    ],
)
def test_recall_sweep_rejects_bad_input(recall, lengths, kwargs, error, match):
    with pytest.raises(error, match=match):
        RecallSweepDisplay.from_predictions(recall, lengths, **kwargs)
    assert plt.get_fignums() == []  # nothing half-drawn is left open


# RequiredLengthDisplay


def test_required_length_bars_along_the_route(sweep, recall):
    display = RequiredLengthDisplay.from_sweep(sweep, target_recall=0.5)
    expected = plain_required_lengths(recall, LENGTHS, 0.5)
    np.testing.assert_array_equal(heights(display.bars_), expected)
    np.testing.assert_allclose(centres(display.bars_), sweep.chunks.query_start)
    colours = display.bars_.get_facecolor()
    for length in np.unique(expected):
        same = colours[expected == length]
        assert np.all(same == same[0])
    assert len({tuple(c) for c in colours}) == len(np.unique(expected))
    assert display.median_line_.get_ydata()[0] == np.median(expected)
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), LENGTHS)
    assert display.colorbar_.ax.get_ylabel() == "sequence length (frames)"
    assert display.ax_.get_xlabel() == "chunk (query frame of window start)"
    assert display.ax_.get_ylabel() == "required sequence length (frames)"
    assert display.ax_.get_legend().get_title().get_text() == "target Recall@1 = 0.5"


def test_required_length_from_predictions_defaults():
    magma = plt.get_cmap("magma")
    display = RequiredLengthDisplay.from_predictions([5, 1, 5, 9], cmap=magma)
    np.testing.assert_allclose(display.bars_.get_facecolor()[1], magma(0))
    np.testing.assert_array_equal(display.lengths, [1, 5, 9])
    np.testing.assert_allclose(centres(display.bars_), [0, 1, 2, 3])
    assert display.ax_.get_xlabel() == "chunk (index)"
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), [1, 5, 9])


@pytest.mark.parametrize(
    ("values", "kwargs", "error", "match"),
    [
        (
            [1, 4],
            {"lengths": [1, 3, 5]},
            ValueError,
            r"must be lengths of the grid \[1, 3, 5\], got \[4\]",
        ),
        ([1, 2.5], {}, ValueError, "required_lengths must hold positive integer"),
        ([0, 3], {}, ValueError, "required_lengths must hold positive integer"),
        ([1, np.nan], {}, ValueError, "required_lengths must be finite"),
        ([[1, 3]], {}, ValueError, "required_lengths must be a 1-D array"),
        ([], {}, ValueError, "required_lengths must hold at least one value"),
        (
            [1, 3],
            {"positions": [0, 1, 2]},
            ValueError,
            r"positions must hold one value per chunk \(2\)",
        ),
        ([1, 3], {"target_recall": 0}, ValueError, "target_recall must be in"),
    ],
)
def test_required_length_rejects_bad_input(values, kwargs, error, match):
    with pytest.raises(error, match=match):
        RequiredLengthDisplay.from_predictions(values, **kwargs)


# AMIScoresDisplay


def test_ami_scores_sorted_with_threshold_and_selection():
    scores = np.array([0.05, 0.3, 0.2, 0.01, 0.125])
    display = AMIScoresDisplay.from_predictions(scores, alpha=0.125)
    np.testing.assert_array_equal(display.order_, [1, 2, 4, 0, 3])
    np.testing.assert_array_equal(heights(display.bars_), [0.3, 0.2, 0.125, 0.05, 0.01])
    colours = [tuple(c) for c in display.bars_.get_facecolor()]
    orange, grey = to_rgba("tab:orange"), to_rgba("tab:gray")
    assert colours == [orange, orange, grey, grey, grey]  # scores_ > alpha, strictly
    assert list(display.threshold_line_.get_ydata()) == [0.125, 0.125]
    assert legend_texts(display.ax_) == ["selected (2 of 5)", "not selected", "alpha = 0.125"]
    assert display.ax_.get_xlabel() == "feature (sorted by AMI score)"
    in_order = AMIScoresDisplay.from_predictions(scores, alpha=0.125, order="feature")
    np.testing.assert_array_equal(heights(in_order.bars_), scores)
    assert in_order.ax_.get_xlabel() == "feature (index)"


def test_ami_scores_from_a_selector_a_pipeline_and_a_modulator(windows_and_table):
    windows, Y = windows_and_table
    variation = AppearanceVariation().fit_transform(windows)
    y = plain_required_lengths(Y, LENGTHS, 0.5)
    selector = AMIFeatureSelector(alpha=0.05, n_bins=3).fit(variation, y)
    pipeline = Pipeline(
        [
            ("variation", AppearanceVariation()),
            ("select", AMIFeatureSelector(alpha=0.05, n_bins=3)),
            ("scale", StandardScaler()),
            ("regress", LinearRegression()),
        ]
    )
    modulator = SeqLengthModulator(pipeline, target_recall=0.5).fit(windows, Y)
    for estimator in (selector, pipeline.fit(windows, y), modulator):
        display = AMIScoresDisplay.from_estimator(estimator, order="feature")
        np.testing.assert_allclose(heights(display.bars_), selector.scores_)
        np.testing.assert_array_equal(display.support, selector.get_support())
        assert display.alpha == 0.05
        plt.close("all")


def test_ami_scores_duck_typed_selector_and_forced_support():
    stand_in = SimpleNamespace(
        scores_=np.array([0.01, 0.02]), alpha=0.125, get_support=lambda: np.array([False, True])
    )
    display = AMIScoresDisplay.from_estimator(stand_in)
    # Nothing passes alpha: the selector kept its best feature, and the figure says so.
    assert legend_texts(display.ax_)[0] == "selected (1 of 2)"


@pytest.mark.parametrize(
    "estimator",
    [AMIFeatureSelector(), LinearRegression(), SeqLengthModulator(), "select"],
)
def test_ami_scores_needs_a_fitted_selector(estimator):
    with pytest.raises(TypeError, match="estimator must be a fitted AMIFeatureSelector"):
        AMIScoresDisplay.from_estimator(estimator)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"scores": [0.1, 0.2], "alpha": -0.1}, ValueError, r"alpha must be in \[0, inf\]"),
        ({"scores": [0.1, np.inf], "alpha": 0.1}, ValueError, "scores must be finite"),
        ({"scores": [0.1, 0.2], "alpha": "high"}, TypeError, "alpha must be a real number"),
        (
            {"scores": [0.1, 0.2], "alpha": 0.1, "support": [1, 0]},
            ValueError,
            "support must be a boolean",
        ),
        (
            {"scores": [0.1, 0.2], "alpha": 0.1, "support": [True]},
            ValueError,
            "support must be a boolean",
        ),
        ({"scores": [0.1, 0.2], "alpha": 0.1, "order": "ascending"}, ValueError, "order must be"),
    ],
)
def test_ami_scores_rejects_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        AMIScoresDisplay.from_predictions(**kwargs)


# OperatingCurveDisplay


def test_operating_curve_points_and_shading():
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
    assert legend_texts(display.ax_) == [
        "fixed lengths (operating curve)",
        "above the operating curve",
        "Ours (66.0 % at length 4)",
        "Ours (no feat. sel.) (58.0 % at length 5)",
    ]
    assert display.ax_.get_ylabel() == "Sects % (chunks meeting the target)"
    assert display.ax_.get_xlabel().startswith("sequence length (frames")
    bare = OperatingCurveDisplay.from_predictions([1, 3], [10, 20], ours=(3, 30), shade=False)
    assert bare.fill_ is None and bare.others_ == {}


@pytest.mark.parametrize("ablation", ["nested", "flat"])
def test_operating_curve_from_report(ablation):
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


def test_operating_curve_from_report_without_ablation():
    display = OperatingCurveDisplay.from_report(report_stand_in(ablation=None))
    assert list(display.others_) == ["Fixed (Train Len)"]


def test_operating_curve_and_profile_from_a_real_report():
    evaluation = pytest.importorskip("skvprseq.evaluation._protocol")
    stand_in = report_stand_in("flat")
    names = ("No Seq", "Ours", "Fixed (Train Len)", "Fixed (Match Len)", "Fixed (Match Sects)")
    row = evaluation.ReportRow
    report = evaluation.ProtocolReport(
        rows=tuple(
            row(name, stand_in.row(name).sects, stand_in.row(name).median_length) for name in names
        ),
        ablation=(row("Ours (no feat. sel.)", 61.0, 9.0),),
        lengths=stand_in.lengths,
        operating_curve=stand_in.operating_curve,
        curve_at_ours=50.0,
        above_curve=True,
        target_recall=stand_in.target_recall,
        split_sizes={"train": 7, "valid": 5, "test": 12},
        query_start=stand_in.query_start,
        predicted_lengths=stand_in.predicted_lengths,
        required_lengths=stand_in.required_lengths,
        test_recall=stand_in.test_recall,
        model=None,
        fixed_model=None,
    )
    curve = OperatingCurveDisplay.from_report(report)
    assert curve.others_["Ours (no feat. sel.)"].get_xydata().tolist() == [[9.0, 61.0]]
    profile = LengthProfileDisplay.from_report(report)
    np.testing.assert_allclose(centres(profile.bars_), report.query_start)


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
            r"ours's sects must be in \[0, 100\]",
        ),
        (([1, 3], [10.0, 20.0]), {"ours": (0, 30)}, ValueError, "ours's median_length must be in"),
        (
            ([1, 3], [10.0, 20.0]),
            {"ours": (3, 30), "others": [(3, 30)]},
            TypeError,
            "others must be a dict",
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


# LengthProfileDisplay


def test_length_profile_bars_target_and_required_lengths():
    predicted, recall = [3, 5, 5, 9], [0.7, 0.4, 0.8, 0.5]
    display = LengthProfileDisplay.from_predictions(
        predicted,
        recall,
        positions=[0, 5, 10, 15],
        target_recall=0.6,
        required_lengths=[3, 7, 5, 11],
        lengths=LENGTHS,
    )
    np.testing.assert_array_equal(heights(display.bars_), recall)
    np.testing.assert_allclose(centres(display.bars_), [0, 5, 10, 15])
    colours = display.bars_.get_facecolor()
    assert np.all(colours[1] == colours[2]) and not np.all(colours[0] == colours[1])
    assert list(display.target_line_.get_ydata()) == [0.6, 0.6]
    assert display.target_line_.get_linestyle() == ":"
    np.testing.assert_array_equal(display.required_line_.get_ydata(), [3, 7, 5, 11])
    assert display.required_line_.axes is display.ax2_
    assert display.ax2_.get_ylabel() == "required sequence length (frames)"
    assert display.colorbar_.ax.get_ylabel() == "predicted sequence length (frames)"
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), LENGTHS)
    assert display.ax_.get_xlabel() == "chunk (query frame of window start)"
    met = 100 * sum(value >= 0.6 for value in recall) / len(recall)
    assert legend_texts(display.ax2_) == [
        f"target Recall@1 = 0.6 (met by {met:.1f} % of chunks)",
        "required length",
    ]
    plain = LengthProfileDisplay.from_predictions(predicted, recall, show_required=False)
    assert plain.ax2_ is None and plain.target_line_ is None and plain.ax_.get_legend() is None
    np.testing.assert_array_equal(plain.lengths, [3, 5, 9])


@pytest.mark.parametrize("kind", ["modulator", "fixed"])
def test_length_profile_from_estimator(windows_and_table, kind):
    windows, Y = windows_and_table
    if kind == "modulator":
        pipeline = Pipeline(
            [
                ("variation", AppearanceVariation()),
                ("select", AMIFeatureSelector(alpha=0.0, n_bins=3)),
                ("regress", LinearRegression()),
            ]
        )
        estimator = SeqLengthModulator(pipeline, target_recall=0.4).fit(windows, Y)
    else:
        estimator = FixedSeqLength(7, target_recall=0.4).fit(windows, Y)
    positions = np.arange(len(Y)) * 5
    display = LengthProfileDisplay.from_estimator(estimator, windows, Y, positions=positions)
    predicted = estimator.predict(windows)
    expected = [Y[i, list(LENGTHS).index(length)] for i, length in enumerate(predicted)]
    np.testing.assert_allclose(heights(display.bars_), expected)
    np.testing.assert_array_equal(
        display.required_line_.get_ydata(), plain_required_lengths(Y, LENGTHS, 0.4)
    )
    assert display.target_line_.get_ydata()[0] == 0.4


def test_length_profile_from_report():
    report = report_stand_in()
    display = LengthProfileDisplay.from_report(report)
    expected = [
        report.test_recall[i, list(LENGTHS).index(length)]
        for i, length in enumerate(report.predicted_lengths)
    ]
    np.testing.assert_allclose(heights(display.bars_), expected)
    np.testing.assert_allclose(centres(display.bars_), report.query_start)
    np.testing.assert_array_equal(display.required_line_.get_ydata(), report.required_lengths)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(1, 40).flatmap(
        lambda n: st.tuples(
            st.lists(st.sampled_from([1, 3, 5, 9]), min_size=n, max_size=n),
            st.lists(st.floats(0, 1), min_size=n, max_size=n),
        )
    )
)
def test_length_profile_heights_and_colours_follow_the_input(data):
    predicted, recall = data
    display = LengthProfileDisplay.from_predictions(predicted, recall, lengths=[1, 3, 5, 9])
    np.testing.assert_array_equal(heights(display.bars_), recall)
    cmap, norm = display.colorbar_.mappable.get_cmap(), display.colorbar_.mappable.norm
    np.testing.assert_allclose(display.bars_.get_facecolor(), cmap(norm(np.array(predicted))))
    plt.close("all")


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (
            ([3, 4], [0.5, 0.5]),
            {"lengths": [1, 3, 5]},
            r"predicted_lengths must be lengths of the grid",
        ),
        (
            ([3, 5], [0.5, 0.5]),
            {"lengths": [1, 3, 5], "required_lengths": [3, 7]},
            "required_lengths must be lengths of the grid",
        ),
        (([3, 5], [0.5, 1.5]), {}, r"recall_at_predicted must hold recall values in \[0, 1\]"),
        (([3, 5], [0.5]), {}, r"recall_at_predicted must hold one value per chunk \(2\)"),
        (([3, 5], [0.5, 0.5]), {"required_lengths": [3]}, "required_lengths must hold one value"),
        (([3, 5], [0.5, 0.5]), {"positions": [0, np.nan]}, "positions must be finite"),
    ],
)
def test_length_profile_rejects_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        LengthProfileDisplay.from_predictions(*args, **kwargs)


def test_length_profile_from_estimator_checks_the_table(windows_and_table):
    windows, Y = windows_and_table
    fixed = FixedSeqLength(7, target_recall=0.4).fit(windows, Y)
    with pytest.raises(ValueError, match="Y must be a recall table"):
        LengthProfileDisplay.from_estimator(fixed, windows, Y[:, :3])
    with pytest.raises(ValueError, match="predicted_lengths must hold one value per chunk"):
        LengthProfileDisplay.from_estimator(fixed, windows[:5], Y)


# All displays


def make_all(sweep):
    report = report_stand_in()
    return {
        "sweep": lambda ax=None: RecallSweepDisplay.from_sweep(sweep, target_recall=0.5, ax=ax),
        "required": lambda ax=None: RequiredLengthDisplay.from_sweep(
            sweep, target_recall=0.5, ax=ax
        ),
        "ami": lambda ax=None: AMIScoresDisplay.from_predictions(
            [0.3, 0.1, 0.2], alpha=0.15, ax=ax
        ),
        "curve": lambda ax=None: OperatingCurveDisplay.from_report(report, ax=ax),
        "profile": lambda ax=None: LengthProfileDisplay.from_report(report, ax=ax),
    }


@pytest.mark.parametrize("name", ["sweep", "required", "ami", "curve", "profile"])
def test_each_display_draws_on_the_given_axes_or_one_new_figure(sweep, name, tmp_path):
    draw = make_all(sweep)[name]
    display = draw()
    assert plt.get_fignums() == [display.figure_.number]
    assert display.ax_.figure is display.figure_
    path = tmp_path / f"{name}.png"
    display.figure_.savefig(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plt.close("all")

    figure, (left, right) = plt.subplots(1, 2)
    display = draw(ax=right)
    assert display.ax_ is right and display.figure_ is figure
    assert plt.get_fignums() == [figure.number]
    assert not left.has_data()
    # plot() draws again on other axes and returns the display.
    _, other = plt.subplots()
    assert display.plot(ax=other) is display and display.ax_ is other


@pytest.mark.parametrize("name", ["sweep", "required", "ami", "curve", "profile"])
def test_each_display_says_how_to_install_matplotlib(sweep, name, monkeypatch):
    draw = make_all(sweep)[name]
    for module in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(ImportError, match=r'pip install "skvprseq\[plot\]"'):
        draw()


def test_inputs_are_not_modified(recall):
    before = recall.copy()
    RecallSweepDisplay.from_predictions(recall, LENGTHS, target_recall=0.5)
    predicted = np.array([3, 5, 5])
    LengthProfileDisplay.from_predictions(predicted, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(recall, before)
    np.testing.assert_array_equal(predicted, [3, 5, 5])


def test_importing_skvprseq_does_not_import_matplotlib():
    code = "import sys, skvprseq; print('matplotlib' in sys.modules)"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"
