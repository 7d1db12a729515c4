import warnings

import numpy as np
import pytest
from fuzzing import FLOATS, FUZZ, INTEGERS, exact_arrays, expect, laid_out, outcome
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.linear_model import Ridge
from sklearn.metrics import adjusted_mutual_info_score
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import KBinsDiscretizer
from sklearn.utils._param_validation import InvalidParameterError
from sklearn.utils.estimator_checks import check_estimator

from skvprseq import AMIFeatureSelector, feature_ami_scores
from skvprseq.model._ami import _adjusted_mutual_info_scores, _quantile_codes


def reference_codes(X, n_bins):
    # The two explicit values are the plain call's defaults from scikit-learn 1.9 on; 1.7 and
    # 1.8 need them spelled out (and warn without them).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        discretizer = KBinsDiscretizer(
            n_bins=n_bins,
            encode="ordinal",
            strategy="quantile",
            quantile_method="averaged_inverted_cdf",
            subsample=None,
        )
        return discretizer.fit_transform(X)


def reference_scores(X, y, n_bins):
    """scikit-learn's AMI, one feature at a time, on KBinsDiscretizer's codes (or raw values)."""
    codes = X if n_bins is None else reference_codes(X, n_bins)
    with warnings.catch_warnings():
        # Raw continuous values make scikit-learn warn that they are not discrete labels.
        warnings.simplefilter("ignore", UserWarning)
        return np.array([adjusted_mutual_info_score(codes[:, j], y) for j in range(codes.shape[1])])


def fit_quietly(selector, X, y):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return selector.fit(X, y)


def random_lengths(rng, n, n_classes=11):
    return rng.integers(0, n_classes, size=n) * 2 + 1


@pytest.mark.parametrize(
    ("n_samples", "n_features", "n_bins"),
    [(1, 3, 10), (2, 2, 2), (7, 5, 10), (60, 16, 4), (150, 40, 10), (400, 12, 25)],
)
def test_scores_equal_sklearn_per_feature(n_samples, n_features, n_bins):
    rng = np.random.default_rng(n_samples)
    y = random_lengths(rng, n_samples)
    X = rng.normal(size=(n_samples, n_features)).astype(np.float32)
    X[:, : n_features // 3] += 0.5 * y[:, None]
    selector = fit_quietly(AMIFeatureSelector(n_bins=n_bins), X, y)
    np.testing.assert_allclose(selector.scores_, reference_scores(X, y, n_bins), rtol=0, atol=1e-9)
    assert selector.scores_.dtype == np.float64


@pytest.mark.parametrize("n_bins", [2, 4, 10, None])
def test_feature_ami_scores_equal_sklearn_per_feature(n_bins):
    rng = np.random.default_rng(8)
    y = random_lengths(rng, 150)
    X = rng.normal(size=(150, 12))
    X[:, :4] += 0.5 * y[:, None]
    X[:, 4] = np.round(X[:, 4])  # ties
    X[:, 5] = 2.0  # constant
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        scores = feature_ami_scores(X, y, n_bins=n_bins)
    np.testing.assert_allclose(scores, reference_scores(X, y, n_bins), rtol=0, atol=1e-9)
    assert scores.dtype == np.float64 and scores.shape == (12,)
    # The selector thresholds these very scores.
    selector = fit_quietly(AMIFeatureSelector(n_bins=n_bins), X, y)
    np.testing.assert_array_equal(selector.scores_, scores)


N_BINS = (
    r"The 'n_bins' parameter of feature_ami_scores must be an int in the range \[2, inf\) or "
    r"None\. Got {} instead\."
)


@pytest.mark.parametrize(
    ("args", "kwargs", "error", "match"),
    [
        ((np.zeros((4, 2)), np.arange(4)), {"n_bins": 1}, ValueError, N_BINS.format("1")),
        ((np.zeros((4, 2)), np.arange(4)), {"n_bins": 2.5}, TypeError, N_BINS.format("2.5")),
        ((np.zeros((4, 2)), np.arange(4)), {"n_bins": True}, TypeError, N_BINS.format("True")),
        ((np.zeros((4, 2)), np.arange(5)), {}, ValueError, "inconsistent numbers of samples"),
        ((np.full((4, 2), np.nan), np.arange(4)), {}, ValueError, "Input X contains NaN"),
    ],
)
def test_feature_ami_scores_bad_input(args, kwargs, error, match):
    with pytest.raises(error, match=match):
        feature_ami_scores(*args, **kwargs)


def test_scores_at_paper_scale():
    rng = np.random.default_rng(0)
    y = random_lengths(rng, 711)
    X = rng.random((711, 300), dtype=np.float32)
    X[:, :30] += 0.05 * y[:, None]
    selector = AMIFeatureSelector().fit(X, y)
    np.testing.assert_allclose(selector.scores_, reference_scores(X, y, 10), rtol=0, atol=1e-9)
    assert selector.get_support()[:30].all() and not selector.get_support()[30:].any()


@st.composite
def labelled_data(draw):
    n_samples = draw(st.integers(1, 40))
    n_features = draw(st.integers(1, 6))
    n_classes = draw(st.integers(1, 8))
    kind = draw(st.sampled_from(["continuous", "ties", "tiny_gaps", "mixed"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    y = rng.integers(0, n_classes, size=n_samples)
    if kind == "continuous":
        X = rng.normal(size=(n_samples, n_features))
    elif kind == "ties":
        X = rng.integers(0, draw(st.integers(1, 5)), size=(n_samples, n_features)).astype(float)
    elif kind == "tiny_gaps":
        X = 3.0 + 1e-9 * rng.integers(0, 3, size=(n_samples, n_features))
    else:
        X = rng.normal(size=(n_samples, n_features)).astype(np.float32)
        X[:, 0] = 1.5
        X[:, -1] = y + rng.normal(0, 0.01, n_samples)
    return X, y


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=labelled_data(), n_bins=st.one_of(st.integers(2, 12), st.none()))
def test_property_scores_equal_sklearn(data, n_bins):
    X, y = data
    selector = fit_quietly(AMIFeatureSelector(n_bins=n_bins), X, y)
    np.testing.assert_allclose(selector.scores_, reference_scores(X, y, n_bins), rtol=0, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(data=labelled_data(), n_bins=st.integers(2, 30))
def test_property_codes_equal_kbinsdiscretizer(data, n_bins):
    X, _ = data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        codes = _quantile_codes(X, n_bins)
    np.testing.assert_array_equal(codes, reference_codes(X, n_bins).T)


@settings(max_examples=100, deadline=None)
@given(
    n_samples=st.integers(1, 50),
    n_codes=st.integers(1, 60),
    n_classes=st.integers(1, 60),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_batched_ami_any_marginals(n_samples, n_codes, n_classes, seed):
    # Arbitrary, non-contiguous codes and skewed classes: the EMI table must be exact for any
    # marginals, not only for the near-equal bins quantiles produce.
    rng = np.random.default_rng(seed)
    codes = rng.integers(0, n_codes, size=(n_samples, 5)) ** 2
    codes[:, 0] = np.arange(n_samples)
    codes[:, 1] = 0
    labels = np.minimum(rng.geometric(0.3, size=n_samples), n_classes) - 1
    _, labels = np.unique(labels, return_inverse=True)
    expected = [adjusted_mutual_info_score(codes[:, j], labels) for j in range(5)]
    np.testing.assert_allclose(
        _adjusted_mutual_info_scores(codes.T, labels), expected, rtol=0, atol=1e-9
    )


@pytest.mark.parametrize("n_samples", [2, 3, 10, 500])
def test_special_cases_match_sklearn(n_samples):
    singletons = np.arange(n_samples)
    codes = np.column_stack([singletons, singletons[::-1], np.zeros(n_samples, int)])
    for labels in (singletons, np.zeros(n_samples, int), singletons % 2):
        expected = [adjusted_mutual_info_score(codes[:, j], labels) for j in range(3)]
        _, classes = np.unique(labels, return_inverse=True)
        np.testing.assert_allclose(
            _adjusted_mutual_info_scores(codes.T, classes), expected, rtol=0, atol=1e-9
        )


def test_get_support_is_scores_above_alpha():
    rng = np.random.default_rng(1)
    y = random_lengths(rng, 200, n_classes=4)
    X = rng.normal(size=(200, 10))
    X[:, [2, 5]] += y[:, None]
    for alpha in (0.0, 0.05, 0.125, 0.3):
        selector = AMIFeatureSelector(alpha=alpha).fit(X, y)
        np.testing.assert_array_equal(selector.get_support(), selector.scores_ > alpha)
    assert selector.get_support(indices=True).tolist() == [2, 5]
    np.testing.assert_array_equal(selector.transform(X), X[:, [2, 5]])
    assert selector.get_feature_names_out().tolist() == ["x2", "x5"]
    assert selector.transform(X.astype(np.float32)).dtype == np.float32


def test_empty_selection_keeps_best_and_warns():
    rng = np.random.default_rng(2)
    y = random_lengths(rng, 100)
    X = rng.normal(size=(100, 8))
    with pytest.warns(UserWarning, match=r"no feature has an AMI score above alpha=0.9; keeping"):
        selector = AMIFeatureSelector(alpha=0.9).fit(X, y)
    assert selector.get_support(indices=True).tolist() == [int(np.argmax(selector.scores_))]
    assert selector.transform(X).shape == (100, 1)


def test_no_warning_when_something_passes():
    rng = np.random.default_rng(3)
    y = random_lengths(rng, 100, n_classes=3)
    X = np.column_stack([y + rng.normal(0, 0.01, 100), rng.normal(size=100)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        AMIFeatureSelector(n_bins=3).fit(X, y)


def test_constant_features_and_narrow_bins_are_binned_like_kbins_without_warnings():
    rng = np.random.default_rng(4)
    X = np.column_stack([np.full(30, 2.0), rng.integers(0, 2, 30), rng.normal(size=30)])
    y = random_lengths(rng, 30, n_classes=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        selector = AMIFeatureSelector(n_bins=5).fit(X, y)
    assert selector.scores_[0] == 0.0
    np.testing.assert_allclose(selector.scores_, reference_scores(X, y, 5), rtol=0, atol=1e-9)


def test_constant_feature_and_constant_y_score_one():
    X = np.column_stack([np.ones(10), np.arange(10.0)])
    selector = fit_quietly(AMIFeatureSelector(), X, np.full(10, 7))
    np.testing.assert_array_equal(selector.scores_, [1.0, 0.0])


def test_raw_values_are_degenerate():
    # n_bins=None: each continuous feature splits the chunks into singletons, MI = EMI = H(y),
    # so every score is ~0 however informative the feature is.
    rng = np.random.default_rng(5)
    y = random_lengths(rng, 300)
    X = np.column_stack([y + rng.normal(0, 0.01, 300), rng.normal(size=(300, 3))])
    raw = fit_quietly(AMIFeatureSelector(n_bins=None), X, y)
    np.testing.assert_allclose(raw.scores_, reference_scores(X, y, None), rtol=0, atol=1e-9)
    assert np.all(np.abs(raw.scores_) < 1e-9)
    assert AMIFeatureSelector().fit(X, y).scores_[0] > 0.5


def test_any_hashable_labels():
    rng = np.random.default_rng(6)
    y = random_lengths(rng, 80, n_classes=3)
    X = rng.normal(size=(80, 4))
    as_text = fit_quietly(AMIFeatureSelector(), X, np.array([f"L{v}" for v in y]))
    as_float = fit_quietly(AMIFeatureSelector(), X, y.astype(float))
    np.testing.assert_allclose(as_text.scores_, as_float.scores_, rtol=0, atol=1e-12)


def test_pipeline_with_ridge():
    rng = np.random.default_rng(7)
    y = random_lengths(rng, 120, n_classes=4)
    X = rng.normal(size=(120, 20))
    X[:, :3] += y[:, None]
    pipe = Pipeline([("select", AMIFeatureSelector()), ("reg", Ridge())]).fit(X, y)
    assert pipe.named_steps["select"].get_support(indices=True).tolist() == [0, 1, 2]
    assert pipe.named_steps["reg"].coef_.shape == (3,)
    assert pipe.predict(X).shape == (120,)
    assert pipe.score(X, y) > 0.9


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_x_is_rejected(bad):
    X = np.ones((10, 3))
    X[4, 1] = bad
    with pytest.raises(ValueError, match=r"Input X contains (NaN|infinity)"):
        AMIFeatureSelector().fit(X, np.arange(10))


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError, match="Found array with dim 3"):
        AMIFeatureSelector().fit(np.zeros((4, 5, 3)), np.arange(4))
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        AMIFeatureSelector().fit(np.zeros((4, 3)), np.arange(5))
    with pytest.raises(ValueError, match="requires y to be passed"):
        AMIFeatureSelector().fit(np.zeros((4, 3)), None)
    selector = fit_quietly(
        AMIFeatureSelector(), np.random.default_rng(0).normal(size=(20, 3)), np.arange(20)
    )
    with pytest.raises(ValueError, match="X has 2 features, but AMIFeatureSelector is expecting 3"):
        selector.transform(np.zeros((4, 2)))


@pytest.mark.parametrize(
    ("params", "name"),
    [
        ({"alpha": -0.1}, "alpha"),
        ({"alpha": "high"}, "alpha"),
        ({"n_bins": 1}, "n_bins"),
        ({"n_bins": 2.5}, "n_bins"),
        ({"n_bins": "auto"}, "n_bins"),
    ],
)
def test_bad_parameters(params, name):
    with pytest.raises(InvalidParameterError, match=f"The '{name}' parameter"):
        AMIFeatureSelector(**params).fit(np.zeros((4, 2)), np.arange(4))


def test_transform_before_fit():
    with pytest.raises(Exception, match="not fitted yet"):
        AMIFeatureSelector().transform(np.zeros((3, 2)))


def test_sklearn_check_estimator():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        check_estimator(AMIFeatureSelector())


# Boolean features are binned as 0/1 numbers, not a numpy error.


def test_boolean_features_score_as_their_0_1_values():
    rng = np.random.default_rng(0)
    X = rng.random((40, 3)) > 0.5
    y = np.where(X[:, 0], 3, 1) + rng.integers(0, 2, 40) * 2
    selector = AMIFeatureSelector(alpha=0.0).fit(X, y)
    expected = [
        adjusted_mutual_info_score(code, y) for code in reference_codes(X.astype(float), 10).T
    ]
    np.testing.assert_allclose(selector.scores_, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(feature_ami_scores(X, y), expected, rtol=1e-12, atol=1e-12)
    assert selector.transform(X).shape[0] == 40


# Fuzzing: any dtype, layout or value; scikit-learn's AMI or a named error.


@FUZZ
@given(
    data=st.data(),
    n_samples=st.integers(2, 25),
    n_features=st.integers(1, 4),
    n_bins=st.sampled_from([2, 3, 10, None]),
)
def test_fuzz_ami_feature_selector(data, n_samples, n_features, n_bins):
    dtypes = FLOATS[1:] + INTEGERS
    X, bad = data.draw(exact_arrays((n_samples, n_features), dtypes=dtypes, high=5))
    if data.draw(st.integers(0, 5)) == 0:
        X, bad = data.draw(laid_out(np.nan_to_num(X.astype(np.float64)) > 2)), None  # booleans
    y = data.draw(arrays(np.int64, n_samples, elements=st.sampled_from([1, 3, 5])))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result, error = outcome(lambda: AMIFeatureSelector(alpha=0.0, n_bins=n_bins).fit(X, y))
    if not expect(error, {"X"} if bad is not None else ()):
        return
    expected = reference_scores(X.astype(np.float64), y, n_bins)
    np.testing.assert_allclose(result.scores_, expected, rtol=0, atol=1e-9)
