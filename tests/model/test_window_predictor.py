"""The paper's model one window at a time, against the fitted modulator's own predict."""

import numpy as np
import pytest
from sklearn.pipeline import Pipeline
from sklearn.tree import DecisionTreeRegressor

from skvprseq import (
    AppearanceVariation,
    FixedSeqLength,
    OnlineLocalizer,
    SeqLengthModulator,
    make_chunks,
    paper_pipeline,
)
from skvprseq.model._window_predictor import window_predictor


@pytest.fixture(scope="module")
def fitted():
    """A small paper pipeline fitted on windows of a route whose appearance varies."""
    rng = np.random.default_rng(0)
    n_frames, n_features = 900, 64
    rate = np.repeat(rng.uniform(0.05, 1.0, size=n_frames // 100 + 1), 100)[:n_frames]
    reference = np.cumsum(rng.normal(size=(n_frames, n_features)) * rate[:, None], axis=0)
    reference = (np.maximum(reference, 0) + 0.05).astype(np.float32)
    chunks = make_chunks(n_frames, size=40, step=10)
    windows = chunks.reference_windows(reference)
    # Harder windows (more variation) need longer sequences.
    variation = windows.std(axis=1).mean(axis=1)
    lengths = np.arange(1, 22, 2)
    recall = np.clip(lengths[None] / (3 + 20 * variation[:, None] / variation.max()), 0, 1)
    return reference, windows, recall


def model(**params):
    pipeline = paper_pipeline(
        select__alpha=0.02,
        regress__hidden_layer_sizes=(16, 16),
        regress__max_epochs=30,
        regress__n_networks=2,
        regress__random_state=0,
        regress__progress=False,
    )
    return pipeline.set_params(**params)


@pytest.mark.parametrize(
    "params", [{}, {"select": "passthrough"}], ids=["selected features", "no selection"]
)
@pytest.mark.parametrize("coverage", [None, 0.9])
def test_one_window_at_a_time_gives_the_lengths_of_predict(fitted, params, coverage):
    reference, windows, recall = fitted
    modulator = SeqLengthModulator(model(**params), target_recall=0.8, coverage=coverage, cv=3)
    modulator.fit(windows, recall)
    predict_window = window_predictor(modulator)
    assert predict_window is not None
    # Windows of every size and place, as a robot's prior gives them.
    rng = np.random.default_rng(1)
    starts = rng.integers(0, 800, size=300)
    sizes = rng.integers(5, 100, size=300)
    views = [reference[s : min(s + m, 900)] for s, m in zip(starts, sizes)]
    expected = modulator.predict(views)
    assert len(np.unique(expected)) > 1
    assert [predict_window(view) for view in views] == expected.tolist()


def test_a_window_sliding_along_the_reference_gives_the_lengths_of_predict(fitted):
    reference, windows, recall = fitted
    modulator = SeqLengthModulator(model(), target_recall=0.8).fit(windows, recall)
    predict_window = window_predictor(modulator)
    # A prior moving on a frame at a time, sometimes two or back, growing and shrinking at the
    # traverse's ends, and jumping (the sums are then computed afresh), for 600 windows:
    # more than WindowPredictor.REFRESH moves in a row.
    rng = np.random.default_rng(3)
    centre, prior = 100.0, []
    for step in range(600):
        centre += rng.choice([1, 1, 1, 2, 0, -1]) if step % 250 else rng.uniform(-80, 80)
        half = 20 + int(5 * np.sin(step / 40))
        start = int(np.clip(centre - half, 0, 899))
        prior.append((start, int(np.clip(centre + half, start + 2, 900))))
    rows = []
    slid = [
        predict_window.slide(lambda lo, hi: rows.append((lo, hi)) or reference[lo:hi], a, b)
        for a, b in prior
    ]
    assert slid == modulator.predict([reference[a:b] for a, b in prior]).tolist()
    assert len(np.unique(slid)) > 1
    # Most steps read the rows that entered and left, not the window.
    assert sum(hi - lo for lo, hi in rows) < 0.2 * sum(b - a for a, b in prior)


def test_other_models_keep_their_predict(fitted):
    _, windows, recall = fitted
    tree = Pipeline([("variation", AppearanceVariation()), ("regress", DecisionTreeRegressor())])
    assert (
        window_predictor(SeqLengthModulator(tree, target_recall=0.8).fit(windows, recall)) is None
    )
    assert window_predictor(FixedSeqLength(5).fit(windows, recall)) is None


def test_a_window_of_another_feature_count_is_named(fitted):
    reference, windows, recall = fitted
    modulator = SeqLengthModulator(model(), target_recall=0.8).fit(windows, recall)
    with pytest.raises(
        ValueError, match="the window has 3 features, but the modulator was fitted on 64"
    ):
        window_predictor(modulator)(reference[:10, :3])


def test_the_localizer_predicts_each_new_window_by_the_fast_path(fitted):
    reference, windows, recall = fitted
    modulator = SeqLengthModulator(model(), target_recall=0.8).fit(windows, recall)
    query = reference + np.random.default_rng(2).normal(scale=0.3, size=reference.shape)
    prior = np.c_[np.clip(np.arange(900) - 20, 0, 860), np.clip(np.arange(900) - 20, 0, 860) + 40]
    localizer = OnlineLocalizer(reference, selector=modulator)
    assert localizer._predict_window is not None
    result = localizer.localize(query.astype(np.float32), prior)
    np.testing.assert_array_equal(
        result.length, modulator.predict([reference[a:b] for a, b in prior])
    )
