import numpy as np
import pytest
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler

from skvprseq import (
    AMIFeatureSelector,
    AppearanceVariation,
    BlockedKFold,
    FixedSeqLength,
    SeqLengthModulator,
    sects_scorer,
)
from skvprseq.model._tree import find_estimator, grid_settings, nested_estimators


def modulator():
    pipeline = Pipeline(
        [
            ("variation", AppearanceVariation()),
            ("select", AMIFeatureSelector(alpha=0.0, n_bins=3)),
            ("skip", "passthrough"),
            ("regress", LinearRegression()),
        ]
    )
    return SeqLengthModulator(pipeline, target_recall=0.4, lengths=[1, 3, 5, 9])


def search():
    return GridSearchCV(
        modulator(), {"target_recall": [0.3, 0.8]}, scoring=sects_scorer, cv=BlockedKFold(2)
    )


@pytest.fixture(scope="module")
def windows_and_table():
    rng = np.random.default_rng(0)
    spread = np.linspace(0.2, 3.0, 40)[rng.permutation(40)]
    windows = rng.standard_normal((40, 8, 3)) * spread[:, None, None]
    # Recall rises with the length, more slowly where the windows vary more.
    Y = 1 - np.exp(-np.array([1, 3, 5, 9]) / (1 + 3 * spread[:, None]))
    return windows, Y


def test_nested_estimators_walk_outermost_first(windows_and_table):
    outer = search()
    inner = outer.estimator
    steps = [step for _, step in inner.estimator.steps]
    assert list(nested_estimators(outer)) == [outer, inner, inner.estimator, *steps[:2], steps[3]]
    # A fitted search leads to its best estimator, a fitted modulator to its fitted estimator.
    fitted = search().fit(*windows_and_table)
    best = fitted.best_estimator_
    walked = list(nested_estimators(fitted))
    assert walked[:3] == [fitted, best, best.estimator_]
    assert best.estimator_ is not best.estimator
    assert [type(e) for e in walked[3:]] == [
        AppearanceVariation,
        AMIFeatureSelector,
        LinearRegression,
    ]
    # Without refit there is no best estimator: the walk goes on to the search's template.
    unrefit = GridSearchCV(
        modulator(), {"target_recall": [0.3]}, scoring=sects_scorer, cv=BlockedKFold(2), refit=False
    ).fit(*windows_and_table)
    assert list(nested_estimators(unrefit))[1] is unrefit.estimator


def test_find_estimator_is_the_outermost_match(windows_and_table):
    def is_selector(estimator):
        return isinstance(estimator, AMIFeatureSelector)

    unfitted = search()
    assert find_estimator(unfitted, is_selector) is unfitted.estimator.estimator["select"]
    fitted = search().fit(*windows_and_table)
    found = find_estimator(fitted, is_selector)
    assert found is fitted.best_estimator_.estimator_["select"]
    assert found.scores_.shape == (3,)
    assert find_estimator(fitted, lambda e: isinstance(e, StandardScaler)) is None
    assert find_estimator(fitted, lambda e: True) is fitted


def test_grid_settings_through_a_search_a_modulator_and_a_pipeline(windows_and_table):
    assert grid_settings(modulator()) == (0.4, [1, 3, 5, 9])
    assert grid_settings(search()) == (0.4, [1, 3, 5, 9])
    # A fitted search: the settings of the best candidate.
    fitted = search().fit(*windows_and_table)
    assert grid_settings(fitted) == (fitted.best_params_["target_recall"], [1, 3, 5, 9])
    pipeline = make_pipeline(StandardScaler(), FixedSeqLength(7, target_recall=0.6, lengths=[1, 7]))
    assert grid_settings(pipeline) == (0.6, [1, 7])
    windows, Y = windows_and_table
    assert grid_settings(pipeline.fit(windows[:, 0, :], Y[:, [0, 3]])) == (0.6, [1, 7])


@pytest.mark.parametrize(
    "estimator", [LinearRegression(), make_pipeline(StandardScaler()), AMIFeatureSelector()]
)
def test_grid_settings_need_a_modulator_somewhere(estimator):
    name = type(estimator).__name__
    with pytest.raises(
        TypeError, match=f"^{name} has no target_recall and lengths, and wraps no estimator"
    ):
        grid_settings(estimator)
