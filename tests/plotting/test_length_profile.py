import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import Pipeline

from skvprseq import AMIFeatureSelector, AppearanceVariation, FixedSeqLength, SeqLengthModulator

plt = pytest.importorskip("matplotlib.pyplot")

from skvprseq.plotting import LengthProfileDisplay  # noqa: E402


def test_length_profile_bars_target_and_required_lengths(artists, paper_lengths):
    predicted, recall = [3, 5, 5, 9], [0.7, 0.4, 0.8, 0.5]
    display = LengthProfileDisplay.from_predictions(
        predicted,
        recall,
        positions=[0, 5, 10, 15],
        target_recall=0.6,
        required_lengths=[3, 7, 5, 11],
        lengths=paper_lengths,
    )
    np.testing.assert_array_equal(artists.heights(display.bars_), recall)
    np.testing.assert_allclose(artists.centres(display.bars_), [0, 5, 10, 15])
    colours = display.bars_.get_facecolor()
    assert np.all(colours[1] == colours[2]) and not np.all(colours[0] == colours[1])
    assert list(display.target_line_.get_ydata()) == [0.6, 0.6]
    assert display.target_line_.get_linestyle() == ":"
    np.testing.assert_array_equal(display.required_line_.get_ydata(), [3, 7, 5, 11])
    assert display.required_line_.axes is display.ax2_
    assert display.ax2_.get_ylabel() == "sequence length (frames)"
    assert display.colorbar_.ax.get_ylabel() == "predicted sequence length (frames)"
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), paper_lengths)
    assert display.ax_.get_xlabel() == "chunk (query frame of window start)"
    met = 100 * sum(value >= 0.6 for value in recall) / len(recall)
    assert artists.legend_texts(display.ax2_) == [
        f"target Recall@1 = 0.6 (met by {met:.1f} % of chunks)",
        "required length",
    ]
    plain = LengthProfileDisplay.from_predictions(predicted, recall, show_required=False)
    assert plain.ax2_ is None and plain.target_line_ is None and plain.ax_.get_legend() is None
    np.testing.assert_array_equal(plain.lengths, [3, 5, 9])


@pytest.mark.parametrize("kind", ["modulator", "fixed"])
def test_length_profile_from_estimator(oracle, artists, paper_lengths, windows_and_table, kind):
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
    expected = oracle.recall_at(Y, estimator.predict(windows), paper_lengths)
    np.testing.assert_allclose(artists.heights(display.bars_), expected)
    np.testing.assert_array_equal(
        display.required_line_.get_ydata(), oracle.required_lengths(Y, paper_lengths, 0.4)
    )
    assert display.target_line_.get_ydata()[0] == 0.4


def test_length_profile_from_report(oracle, artists, report_stand_in):
    report = report_stand_in()
    display = LengthProfileDisplay.from_report(report)
    expected = oracle.recall_at(report.test_recall, report.predicted_lengths, report.lengths)
    np.testing.assert_allclose(artists.heights(display.bars_), expected)
    np.testing.assert_allclose(artists.centres(display.bars_), report.query_start)
    np.testing.assert_array_equal(display.required_line_.get_ydata(), report.required_lengths)


def test_length_profile_from_a_real_report(artists, real_report):
    profile = LengthProfileDisplay.from_report(real_report)
    np.testing.assert_allclose(artists.centres(profile.bars_), real_report.query_start)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(1, 40).flatmap(
        lambda n: st.tuples(
            st.lists(st.sampled_from([1, 3, 5, 9]), min_size=n, max_size=n),
            st.lists(st.floats(0, 1), min_size=n, max_size=n),
        )
    )
)
def test_length_profile_heights_and_colours_follow_the_input(artists, data):
    predicted, recall = data
    display = LengthProfileDisplay.from_predictions(predicted, recall, lengths=[1, 3, 5, 9])
    np.testing.assert_array_equal(artists.heights(display.bars_), recall)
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
        LengthProfileDisplay.from_estimator(fixed, windows, Y[:5])


def test_length_profile_of_per_query_lengths(oracle, artists, paper_lengths, per_query_report):
    report = per_query_report
    display = LengthProfileDisplay.from_report(report, method="Adaptive (query)")
    chosen = report.test_lengths["Adaptive (query)"]
    recall = oracle.per_query_recall(report.test_correct, chosen, paper_lengths)
    np.testing.assert_allclose(artists.heights(display.bars_), recall)
    np.testing.assert_allclose(display.mean_line_.get_ydata(), chosen.mean(axis=1))
    np.testing.assert_array_equal(display.predicted_lengths, chosen)
    assert "median of the queries'" in display.colorbar_.ax.get_ylabel()
    with pytest.raises(ValueError, match="method must be one of"):
        LengthProfileDisplay.from_report(report, method="Nope")
    with pytest.raises(ValueError, match=r"must have shape \(3, 4\)"):
        LengthProfileDisplay.from_estimator(
            report.models["Adaptive (query)"],
            np.zeros((3, 5, len(paper_lengths))),
            np.zeros((3, 4, len(paper_lengths)), bool),
        )
