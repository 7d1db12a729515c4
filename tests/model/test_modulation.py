import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.ndimage import gaussian_filter1d
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import GridSearchCV
from sklearn.neighbors import KNeighborsRegressor
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import get_tags
from sklearn.utils._param_validation import InvalidParameterError

from skvprseq import (
    AMIFeatureSelector,
    AppearanceVariation,
    BlockedKFold,
    FixedSeqLength,
    SeqLengthModulator,
    SeqLengthRegressor,
    chunk_gap,
    ground_truth_from_tolerance,
    make_chunks,
    most_sects_then_shortest,
    neg_median_length_scorer,
    paper_pipeline,
    sects_scorer,
    sequence_sweep,
)
from skvprseq.model._coverage import coverage_bound, worst_stretch

SMALL = {"regress__hidden_layer_sizes": (16,), "regress__max_epochs": 15}


def _route(n_frames=1000, n_features=32, informative=12, seed=0):
    """A route whose rate of appearance change varies, seen twice with query noise."""
    rng = np.random.default_rng(seed)
    z = gaussian_filter1d(rng.standard_normal(n_frames), 40)
    speed = 0.05 + 0.95 * (z - z.min()) / (z.max() - z.min())
    reference = rng.standard_normal((n_frames, n_features))
    steps = rng.standard_normal((n_frames, informative)) * 0.35 * speed[:, None]
    reference[:, :informative] = np.cumsum(steps, axis=0)
    query = reference + 0.2 * reference[:, :informative].std() * rng.standard_normal(
        reference.shape
    )
    query[:, informative:] = rng.standard_normal((n_frames, n_features - informative))
    return query.astype(np.float32), reference.astype(np.float32)


@pytest.fixture(scope="module")
def route():
    query, reference = _route()
    chunks = make_chunks(len(reference), size=75, step=5)
    ground_truth = ground_truth_from_tolerance(len(reference), tolerance=2)
    recall = sequence_sweep(query, reference, ground_truth, chunks, progress=False).recall
    return chunks, chunks.reference_windows(reference), recall


def test_paper_pipeline_steps_and_params():
    pipeline = paper_pipeline(select__alpha=0.1, regress__gamma=0.5, memory=None)
    assert [name for name, _ in pipeline.steps] == ["variation", "select", "scale", "regress"]
    kinds = [AppearanceVariation, AMIFeatureSelector, StandardScaler, SeqLengthRegressor]
    assert [type(step) for _, step in pipeline.steps] == kinds
    assert pipeline.get_params()["select__alpha"] == 0.1
    assert pipeline.get_params()["regress__gamma"] == 0.5
    assert paper_pipeline().get_params()["regress__hidden_layer_sizes"] == (128, 128, 128)
    with pytest.raises(ValueError, match="Invalid parameter"):
        paper_pipeline(regress__nope=1)


@given(
    Y=arrays(np.float64, st.tuples(st.integers(2, 25), st.just(11)), elements=st.floats(0, 1)),
    target=st.floats(0.05, 1.0),
)
def test_modulator_fits_its_estimator_to_the_required_lengths(oracle, paper_lengths, Y, target):
    # A 1-nearest-neighbour regressor returns its training labels on the training rows, so
    # the modulator's predictions there are exactly the labels it derived from Y.
    X = np.arange(len(Y), dtype=np.float64)[:, None]
    modulator = SeqLengthModulator(KNeighborsRegressor(n_neighbors=1), target_recall=target)
    predicted = modulator.fit(X, Y).predict(X)
    required = oracle.required_lengths(Y, paper_lengths, target)
    np.testing.assert_array_equal(predicted, required)
    assert modulator.score(X, Y) == pytest.approx(oracle.sects(Y, required, paper_lengths, target))
    assert predicted.dtype == np.int64


@given(
    Y=arrays(np.float64, st.tuples(st.integers(1, 25), st.just(11)), elements=st.floats(0, 1)),
    target=st.floats(0.05, 1.0),
)
def test_fixed_train_length_is_the_smallest_meeting_the_target_on_average(
    oracle, paper_lengths, Y, target
):
    fixed = FixedSeqLength(target_recall=target).fit(np.zeros((len(Y), 2)), Y)
    want = oracle.fixed_train_length(Y, paper_lengths, target)
    assert fixed.length_ == want
    np.testing.assert_array_equal(fixed.predict(np.zeros((3, 5, 2))), [want] * 3)


def test_fixed_length_given():
    Y = np.tile(np.linspace(0, 1, 11), (4, 1))
    fixed = FixedSeqLength(9, target_recall=0.9).fit([None] * 4, Y)
    assert fixed.length_ == 9
    assert fixed.score([None] * 4, Y) == 0.0
    with pytest.raises(ValueError, match=r"length=4 is not one of lengths \[1, 3"):
        FixedSeqLength(4).fit([None] * 4, Y)


@pytest.mark.slow
def test_paper_model_on_windows_predicts_grid_lengths(oracle, paper_lengths, route):
    chunks, windows, Y = route
    model = paper_pipeline(regress__random_state=0, **SMALL)
    modulator = SeqLengthModulator(model, target_recall=0.5).fit(windows, Y)
    predicted = modulator.predict(windows)
    assert predicted.shape == (len(chunks),) and np.isin(predicted, paper_lengths).all()
    raw = modulator.estimator_.predict(windows)
    np.testing.assert_array_equal(predicted, oracle.snap(raw, paper_lengths))
    # A sequence of 2-D windows is the same input.
    np.testing.assert_array_equal(modulator.predict(list(windows)), predicted)
    assert modulator.estimator is model and modulator.estimator_ is not model


def test_default_estimator_is_the_paper_pipeline(route):
    _, windows, Y = route
    modulator = SeqLengthModulator(target_recall=0.5).fit(windows[:120], Y[:120])
    assert isinstance(modulator.estimator_, Pipeline)
    assert [name for name, _ in modulator.estimator_.steps] == [
        "variation",
        "select",
        "scale",
        "regress",
    ]
    assert modulator.estimator is None


def test_tags_are_honest():
    tags = get_tags(SeqLengthModulator())
    assert tags.input_tags.three_d_array and not tags.input_tags.two_d_array
    assert tags.target_tags.required and tags.target_tags.multi_output
    assert not tags.target_tags.single_output
    two_d = get_tags(SeqLengthModulator(paper_pipeline()[1:]))
    assert two_d.input_tags.two_d_array and not two_d.input_tags.three_d_array
    fixed = get_tags(FixedSeqLength())
    assert fixed.input_tags.two_d_array and fixed.input_tags.three_d_array


def _windows_and_table(n=30, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, 10, 4)), np.sort(rng.random((n, 11)), axis=1)


@pytest.mark.parametrize("model", [SeqLengthModulator, FixedSeqLength])
@pytest.mark.parametrize(
    ("params", "fit_args", "error", "match"),
    [
        ({}, lambda X, Y: (X, Y[:, :10]), ValueError, r"shape \(n_chunks, 11\)"),
        ({}, lambda X, Y: (X, Y * 2), ValueError, r"recall values in \[0, 1\]"),
        ({}, lambda X, Y: (X, -Y), ValueError, r"recall values in \[0, 1\]"),
        ({}, lambda X, Y: (X[:5], Y), ValueError, "X holds 5 chunks but"),
        ({"target_recall": 0.0}, None, InvalidParameterError, "'target_recall' parameter"),
        ({"target_recall": 1.2}, None, InvalidParameterError, "'target_recall' parameter"),
        ({"lengths": [3, 1, 5]}, None, ValueError, "strictly increasing positive integers"),
        ({"lengths": [0, 1, 2]}, None, ValueError, "strictly increasing positive integers"),
        ({"lengths": [1.5, 2, 3]}, None, TypeError, "lengths must hold integers"),
    ],
)
def test_bad_input(model, params, fit_args, error, match):
    X, Y = _windows_and_table()
    if "lengths" in params:
        Y = Y[:, :3]
    args = fit_args(X, Y) if fit_args else (X, Y)
    with pytest.raises(error, match=match):
        model(**params).fit(*args)


def test_bad_windows_and_estimator_parameters():
    X, Y = _windows_and_table()
    with pytest.raises(ValueError, match="X must be a 3-D array of windows"):
        SeqLengthModulator().fit(X[:, 0, :], Y)
    with pytest.raises(ValueError, match="Found array with dim 3"):
        SeqLengthModulator(paper_pipeline()[1:]).fit(X, Y)
    X_nan = X.copy()
    X_nan[7, 3, 1] = np.nan
    with pytest.raises(ValueError, match="row 7 holds NaN"):
        SeqLengthModulator().fit(X_nan, Y)
    for name in ("select__alpha", "regress__beta", "regress__gamma"):
        with pytest.raises(InvalidParameterError, match=name.split("__")[1]):
            SeqLengthModulator(paper_pipeline(**{name: -0.1})).fit(X, Y)
    with pytest.raises(InvalidParameterError, match="'estimator' parameter"):
        SeqLengthModulator(estimator="mlp").fit(X, Y)


@pytest.mark.parametrize("model", [SeqLengthModulator(), FixedSeqLength()])
def test_predict_and_score_before_fit(model):
    X, Y = _windows_and_table()
    with pytest.raises(NotFittedError):
        model.predict(X)
    with pytest.raises(NotFittedError):
        model.score(X, Y)


@pytest.mark.slow
def test_grid_search_picks_most_sects_then_shortest(oracle, paper_lengths, route):
    chunks, windows, Y = route
    base = SeqLengthModulator(paper_pipeline(regress__random_state=0, **SMALL), target_recall=0.5)
    grid = {
        "estimator__select__alpha": [0.02, 0.125],
        "estimator__regress__beta": [1.0, 2.0],
        "estimator__regress__gamma": [0.01, 0.3],
    }
    search = GridSearchCV(
        base,
        grid,
        scoring={"sects": sects_scorer, "median_length": neg_median_length_scorer},
        refit=most_sects_then_shortest,
        cv=BlockedKFold(3, gap=chunk_gap(chunks)),
    ).fit(windows, Y)
    results = search.cv_results_
    sects = np.asarray(results["mean_test_sects"])
    lengths = -np.asarray(results["mean_test_median_length"])
    tied = [i for i in range(len(sects)) if np.isclose(sects[i], sects.max())]
    shortest = min(lengths[i] for i in tied)
    assert search.best_index_ == min(i for i in tied if lengths[i] == shortest)
    best = results["params"][search.best_index_]
    assert search.best_params_ == best
    assert search.best_estimator_.estimator_["select"].alpha == best["estimator__select__alpha"]
    # Each split score is the Sects% of that fold's test block, recomputed here.
    folds = list(BlockedKFold(3, gap=chunk_gap(chunks)).split(windows))
    candidate = clone(base).set_params(**best)
    for k, (train, test) in enumerate(folds):
        fitted = clone(candidate).fit(windows[train], Y[train])
        predicted = fitted.predict(windows[test])
        assert results[f"split{k}_test_sects"][search.best_index_] == pytest.approx(
            oracle.sects(Y[test], predicted, paper_lengths, 0.5)
        )
        assert results[f"split{k}_test_median_length"][search.best_index_] == -np.median(predicted)


@pytest.mark.slow
def test_precomputed_variation_gives_the_same_search(route):
    _, windows, Y = route
    variation = AppearanceVariation().fit_transform(windows)
    grid = {"estimator__regress__gamma": [0.01, 0.3]}
    scoring = {"sects": sects_scorer, "median_length": neg_median_length_scorer}

    def search(model, X):
        return GridSearchCV(
            SeqLengthModulator(model, target_recall=0.5),
            grid,
            scoring=scoring,
            refit=most_sects_then_shortest,
            cv=BlockedKFold(3, gap=14),
        ).fit(X, Y)

    full = search(paper_pipeline(regress__random_state=0, **SMALL), windows)
    precomputed = search(paper_pipeline(regress__random_state=0, **SMALL)[1:], variation)
    for key in ("mean_test_sects", "mean_test_median_length", "split0_test_sects"):
        np.testing.assert_array_equal(full.cv_results_[key], precomputed.cv_results_[key])
    np.testing.assert_array_equal(full.predict(windows), precomputed.predict(variation))


def test_pipeline_memory_computes_the_variation_once_per_fold(route, tmp_path, monkeypatch):
    _, windows, Y = route
    calls = []
    original = AppearanceVariation.fit_transform

    def counting(self, X, y=None, **params):
        calls.append(len(X))
        return original(self, X, y, **params)

    monkeypatch.setattr(AppearanceVariation, "fit_transform", counting)
    grid = {"estimator__regress__gamma": [0.01, 0.1, 0.3]}
    results = {}
    for memory in (None, str(tmp_path)):
        calls.clear()
        model = paper_pipeline(regress__random_state=0, memory=memory, **SMALL)
        search = GridSearchCV(
            SeqLengthModulator(model, target_recall=0.5),
            grid,
            scoring=sects_scorer,
            cv=BlockedKFold(2, gap=14),
        ).fit(windows, Y)
        results[memory] = (len(calls), search.cv_results_["mean_test_score"])
    # 3 candidates x 2 folds + the refit, against one per distinct training set.
    assert results[None][0] == 3 * 2 + 1
    assert results[str(tmp_path)][0] == 2 + 1
    np.testing.assert_array_equal(results[None][1], results[str(tmp_path)][1])


# Coverage (Definitions: def-coverage): the cheapest setting whose lower bound of Sects %
# reaches 100 c; the bound itself is tested against a plain bootstrap loop in test_coverage.py.


def plain_cheapest(oracle, met, costs, coverage, block_size, level):
    """The cheapest setting whose bound and worst stretch reach the coverage (ties: the
    higher of the smaller of the two, then the first), else the safest: the highest of it,
    then the highest Sects %, then the cheapest; and whether the coverage is supported."""
    bound = coverage_bound(np.array(met), block_size=block_size, confidence_level=level)
    n_chunks = len(met[0])
    n_stretches = max(1, min(4, n_chunks // (2 * block_size)))
    worst = worst_stretch(np.array(met), block_size)
    bound = oracle.coverage_criterion(bound, worst, n_stretches, level)
    sects = [np.mean(row) for row in met]
    settings = list(range(len(met)))
    reaching = [i for i in settings if bound[i] >= 100 * coverage - 1e-9]
    if reaching and oracle.enough_for_a_promise(n_chunks, block_size):
        return min(reaching, key=lambda i: (costs[i], -bound[i], i)), True
    return min(settings, key=lambda i: (-bound[i], -sects[i], costs[i], i)), False


@pytest.mark.parametrize("level", [None, 0.9])
@given(
    Y=arrays(np.float64, st.tuples(st.integers(2, 40), st.just(11)), elements=st.floats(0, 1)),
    target=st.floats(0.05, 1.0),
    coverage=st.floats(0.05, 1.0),
    block_size=st.integers(1, 4),
)
def test_fixed_coverage_is_the_shortest_length_whose_bound_reaches_it(
    oracle, paper_lengths, Y, target, coverage, block_size, level
):
    met = [[row[column] >= target for row in Y] for column in range(len(paper_lengths))]
    column, supported = plain_cheapest(
        oracle, met, list(paper_lengths), coverage, block_size, level
    )
    fixed = FixedSeqLength(
        target_recall=target, coverage=coverage, confidence_level=level, block_size=block_size
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fixed.fit(np.zeros((len(Y), 1)), Y)
    assert fixed.length_ == paper_lengths[column]
    assert fixed.coverage_["supported"] == supported
    assert any("cannot be promised" in str(w.message) for w in caught) == (not supported)


@pytest.mark.parametrize("level", [None, 0.9])
def test_modulator_coverage_offset_is_the_cheapest_out_of_fold(oracle, paper_lengths, route, level):
    chunks, windows, recall = route
    variation = AppearanceVariation().fit_transform(windows)
    estimator = Pipeline([("scale", StandardScaler()), ("knn", KNeighborsRegressor(5))])
    folds = BlockedKFold(4, gap=chunk_gap(chunks))
    target, coverage, block_size = 0.6, 0.5, chunk_gap(chunks) + 1
    modulator = SeqLengthModulator(
        estimator,
        target_recall=target,
        coverage=coverage,
        confidence_level=level,
        block_size=block_size,
        cv=folds,
    )
    modulator.fit(variation, recall)
    # Out-of-fold predictions by hand, then every offset's chunks.
    required = oracle.required_lengths(recall, list(paper_lengths), target)
    raw = np.empty(len(recall))
    for train, test in folds.split(variation):
        raw[test] = clone(estimator).fit(variation[train], required[train]).predict(variation[test])
    columns = [
        list(paper_lengths).index(length) for length in oracle.snap(raw, list(paper_lengths))
    ]
    offsets = range(-10, 11)
    shifted = [[min(max(c + k, 0), 10) for c in columns] for k in offsets]
    predicted = [[paper_lengths[c] for c in cols] for cols in shifted]
    met = [
        [recall[i][list(paper_lengths).index(p[i])] >= target for i in range(len(p))]
        for p in predicted
    ]
    costs = [np.mean(p) for p in predicted]
    best, supported = plain_cheapest(oracle, met, costs, coverage, block_size, level)
    assert modulator.offset_ == offsets[best]
    assert modulator.coverage_["supported"] == supported
    assert modulator.coverage_["n_windows"] == pytest.approx(len(recall) / block_size)
    # Predictions are the fitted estimator's, snapped, then moved by the offset.
    base = oracle.snap(modulator.estimator_.predict(variation), list(paper_lengths))
    moved = [
        paper_lengths[min(max(list(paper_lengths).index(b) + modulator.offset_, 0), 10)]
        for b in base
    ]
    np.testing.assert_array_equal(modulator.predict(variation), moved)


def test_coverage_is_checked():
    Y = np.full((4, 11), 0.5)
    X = np.zeros((4, 1))
    with pytest.raises(ValueError, match="give length or coverage"):
        FixedSeqLength(3, coverage=0.5).fit(X, Y)
    for model in (FixedSeqLength(coverage=1.5), SeqLengthModulator(coverage=0.0)):
        with pytest.raises(InvalidParameterError, match="'coverage' parameter"):
            model.fit(X, Y)
    for model in (
        FixedSeqLength(coverage=0.5, confidence_level=1.0),
        SeqLengthModulator(coverage=0.5, confidence_level=0),
    ):
        with pytest.raises(InvalidParameterError, match="'confidence_level' parameter"):
            model.fit(X, Y)
    with pytest.raises(InvalidParameterError, match="'block_size' parameter"):
        FixedSeqLength(coverage=0.5, block_size=0).fit(X, Y)
    modulator = SeqLengthModulator(KNeighborsRegressor(1), coverage=0.5, cv="folds")
    with pytest.raises(InvalidParameterError, match="'cv' parameter"):
        modulator.fit(X, Y)


# Silent acceptance and raw errors of the modulators.


@pytest.mark.parametrize("length", [True, np.True_, 3.0])
def test_fixed_length_must_be_an_integer(length):
    Y = np.full((2, 11), 0.6)
    with pytest.raises(TypeError, match="The 'length' parameter of FixedSeqLength must be an int"):
        FixedSeqLength(length=length).fit([0, 0], Y)
    assert FixedSeqLength(length=np.int64(3)).fit([0, 0], Y).length_ == 3


def test_nested_search_over_the_default_pipeline_says_what_to_pass():
    rng = np.random.default_rng(0)
    windows, Y = rng.random((10, 5, 3)), np.sort(rng.random((10, 11)), axis=1)
    search = GridSearchCV(SeqLengthModulator(), {"estimator__select__alpha": [0.1]}, cv=2)
    with pytest.raises(ValueError, match=r"estimator=None.*SeqLengthModulator\(paper_pipeline\(\)"):
        search.fit(windows, Y)
    # Giving the estimator in the same call, or beforehand, is fine.
    modulator = SeqLengthModulator().set_params(
        estimator=paper_pipeline(), estimator__select__alpha=0.3
    )
    assert modulator.get_params()["estimator__select__alpha"] == 0.3
    assert SeqLengthModulator().set_params(target_recall=0.7).target_recall == 0.7


def test_length_lists_in_messages_are_plain_numbers():
    modulator = FixedSeqLength(lengths=np.array([1, 3, 5]))
    with pytest.raises(ValueError, match=r"the lengths \[1, 3, 5\], got shape") as info:
        modulator.fit([0, 0], np.zeros((2, 4)))
    assert "np.int64" not in str(info.value)


def test_coverage_with_the_selection_passed_through():
    # The ablation's pipeline ("select": "passthrough") calibrated to a coverage: the
    # stateless head before the fitted steps skips the passed-through step (it failed).
    from sklearn.linear_model import Ridge
    from sklearn.pipeline import Pipeline

    from skvprseq import AMIFeatureSelector, AppearanceVariation, SeqLengthModulator

    rng = np.random.default_rng(0)
    windows = rng.random((60, 10, 6)).astype(np.float32)
    recall = np.sort(rng.random((60, 11)), axis=1)
    pipeline = Pipeline(
        [
            ("variation", AppearanceVariation()),
            ("select", AMIFeatureSelector()),
            ("regress", Ridge()),
        ]
    ).set_params(select="passthrough")
    modulator = SeqLengthModulator(pipeline, target_recall=0.5, coverage=0.8, cv=3)
    modulator.fit(windows, recall)
    assert modulator.coverage_ is not None
