import numpy as np
import pytest

pytest.importorskip("matplotlib.pyplot")

from sklearn.metrics import auc, precision_recall_curve

from skvprseq import vpr_metrics
from skvprseq.plotting import LengthPrecisionRecallDisplay


def test_one_step_curve_per_length_from_sklearn(artists):
    rng = np.random.default_rng(0)
    correct = rng.random((200, 3)) < [0.3, 0.6, 0.9]
    confidence = rng.normal(size=(200, 3)) + correct
    display = LengthPrecisionRecallDisplay.from_predictions(
        correct, confidence, lengths=[1, 5, 9], name="a pair"
    )
    for column, length in enumerate([1, 5, 9]):
        precision, recall, _ = precision_recall_curve(correct[:, column], confidence[:, column])
        line = display.lines_[length]
        np.testing.assert_array_equal(line.get_xdata(), recall)
        np.testing.assert_array_equal(line.get_ydata(), precision)
        assert line.get_drawstyle() == "steps-post"
        assert display.auc_pr[length] == pytest.approx(auc(recall, precision))
    assert artists.legend_texts(display.ax_)[1] == f"L = 5 (AUC {display.auc_pr[5]:.3f})"
    colours = {tuple(line.get_color()) for line in display.lines_.values()}
    assert len(colours) == 3
    assert display.ax_.get_title() == "a pair" and display.ax_.get_ylabel() == "precision"
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), [1, 5, 9])


def test_from_sweep_draws_the_metrics_of_the_sweep(per_query_report):
    sweep = per_query_report.sweep
    display = LengthPrecisionRecallDisplay.from_sweep(sweep, lengths=[1, 21])
    assert sorted(display.lines_) == [1, 21]
    metrics = vpr_metrics(sweep)
    assert display.auc_pr[21] == pytest.approx(metrics.auc_pr[-1])
    window = LengthPrecisionRecallDisplay.from_sweep(sweep, queries="window", lengths=[21])
    assert window.auc_pr[21] == pytest.approx(vpr_metrics(sweep, queries="window").auc_pr[-1])


def test_a_length_without_a_correct_match_has_no_curve():
    correct = np.array([[False, True], [False, False], [False, True]])
    display = LengthPrecisionRecallDisplay.from_predictions(
        correct, np.ones((3, 2)), lengths=[1, 3]
    )
    assert sorted(display.lines_) == [3]


@pytest.mark.parametrize(
    ("correct", "confidence", "kwargs", "error", "match"),
    [
        (np.ones((4, 2)), np.ones((4, 2)), {}, TypeError, "correct must be a boolean array"),
        (np.ones((4, 3), bool), np.ones((4, 3)), {}, ValueError, r"n_lengths = 2, got \(4, 3\)"),
        (np.ones((4, 2), bool), np.ones((5, 2)), {}, ValueError, "must have one shape"),
        (np.ones((4, 2), bool), np.full((4, 2), np.nan), {}, ValueError, "not NaN"),
        (np.ones((4, 2), bool), np.ones((4, 2)), {"shown": [7]}, ValueError, "of the grid"),
    ],
)
def test_bad_input_is_named(correct, confidence, kwargs, error, match):
    with pytest.raises(error, match=match):
        LengthPrecisionRecallDisplay.from_predictions(correct, confidence, lengths=[1, 3], **kwargs)


def test_from_sweep_needs_a_sweep():
    with pytest.raises(
        TypeError,
        match=r"The 'sweep' parameter of LengthPrecisionRecallDisplay\.from_sweep must be a "
        r"SweepResult .* Got \[1, 2\] instead",
    ):
        LengthPrecisionRecallDisplay.from_sweep([1, 2])
