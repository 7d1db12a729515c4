from types import SimpleNamespace

import numpy as np
import pytest
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from skvprseq import AMIFeatureSelector, AppearanceVariation, SeqLengthModulator

plt = pytest.importorskip("matplotlib.pyplot")
from matplotlib.colors import to_rgba  # noqa: E402

from skvprseq.plotting import AMIScoresDisplay  # noqa: E402


def test_ami_scores_sorted_with_threshold_and_selection(artists):
    scores = np.array([0.05, 0.3, 0.2, 0.01, 0.125])
    display = AMIScoresDisplay.from_predictions(scores, alpha=0.125)
    np.testing.assert_array_equal(display.order_, [1, 2, 4, 0, 3])
    np.testing.assert_array_equal(artists.heights(display.bars_), [0.3, 0.2, 0.125, 0.05, 0.01])
    colours = [tuple(c) for c in display.bars_.get_facecolor()]
    orange, grey = to_rgba("tab:orange"), to_rgba("tab:gray")
    assert colours == [orange, orange, grey, grey, grey]  # scores_ > alpha, strictly
    assert list(display.threshold_line_.get_ydata()) == [0.125, 0.125]
    assert artists.legend_texts(display.ax_) == [
        "selected (2 of 5)",
        "not selected",
        "alpha = 0.125",
    ]
    assert display.ax_.get_xlabel() == "feature (sorted by AMI score)"
    in_order = AMIScoresDisplay.from_predictions(scores, alpha=0.125, order="feature")
    np.testing.assert_array_equal(artists.heights(in_order.bars_), scores)
    assert in_order.ax_.get_xlabel() == "feature (index)"


def test_ami_scores_from_a_selector_a_pipeline_and_a_modulator(
    oracle, artists, paper_lengths, windows_and_table
):
    windows, Y = windows_and_table
    variation = AppearanceVariation().fit_transform(windows)
    y = oracle.required_lengths(Y, paper_lengths, 0.5)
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
        np.testing.assert_allclose(artists.heights(display.bars_), selector.scores_)
        np.testing.assert_array_equal(display.support, selector.get_support())
        assert display.alpha == 0.05
        plt.close("all")


def test_ami_scores_duck_typed_selector_and_forced_support(artists):
    stand_in = SimpleNamespace(
        scores_=np.array([0.01, 0.02]), alpha=0.125, get_support=lambda: np.array([False, True])
    )
    display = AMIScoresDisplay.from_estimator(stand_in)
    # Nothing passes alpha: the selector kept its best feature, and the figure says so.
    assert artists.legend_texts(display.ax_)[0] == "selected (1 of 2)"


@pytest.mark.parametrize(
    "estimator",
    [AMIFeatureSelector(), LinearRegression(), SeqLengthModulator(), "select"],
)
def test_ami_scores_needs_a_fitted_selector(estimator):
    with pytest.raises(TypeError, match="estimator must be a fitted AMIFeatureSelector"):
        AMIScoresDisplay.from_estimator(estimator)


ALPHA = (
    r"The 'alpha' parameter of AMIScoresDisplay\.from_predictions must be a finite float in the "
    r"range \[0\.0, inf\)\. Got {} instead\."
)
ORDER = r"The 'order' parameter of AMIScoresDisplay\.plot must be a str among .* Got 'ascending'"


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"scores": [0.1, 0.2], "alpha": -0.1}, ValueError, ALPHA.format(r"-0\.1")),
        ({"scores": [0.1, np.inf], "alpha": 0.1}, ValueError, "scores must be finite"),
        ({"scores": [0.1, 0.2], "alpha": "high"}, TypeError, ALPHA.format("'high'")),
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
        ({"scores": [0.1, 0.2], "alpha": 0.1, "order": "ascending"}, ValueError, ORDER),
    ],
)
def test_ami_scores_rejects_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        AMIScoresDisplay.from_predictions(**kwargs)
