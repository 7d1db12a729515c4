"""scikit-learn's common estimator checks: all of them for the 2-D estimators, the data-free
ones for the estimators that take 3-D input (chunk windows, per-query outcomes, images), and
the parameter validation for every estimator of the package."""

import importlib
import inspect
import pkgutil

import pytest
from sklearn.base import BaseEstimator
from sklearn.utils import estimator_checks
from sklearn.utils.estimator_checks import check_param_validation, parametrize_with_checks

import skvprseq
from skvprseq import (
    AMIFeatureSelector,
    AppearanceVariation,
    FixedSeqLength,
    QueryAdaptiveLength,
    SeqLengthModulator,
    SeqLengthRegressor,
    paper_pipeline,
)
from skvprseq.datasets import HOGDescriptor, PatchNormalizedThumbnail


def _expected_failures(estimator):
    if isinstance(estimator, SeqLengthRegressor):
        return {
            "check_regressors_train": (
                "asymmetric loss by design: with gamma = beta / 100 the network over-predicts "
                "(an upper expectile, not the mean), so R^2 on sklearn's toy data stays below "
                "0.5; with gamma == beta the check passes"
            )
        }
    return {}


@parametrize_with_checks(
    [AMIFeatureSelector(), SeqLengthRegressor((16,), max_epochs=50, random_state=0)],
    expected_failed_checks=_expected_failures,
)
def test_sklearn_compatible_estimator(estimator, check):
    check(estimator)


DATA_FREE_CHECKS = [
    estimator_checks.check_do_not_raise_errors_in_init_or_set_params,
    estimator_checks.check_estimator_cloneable,
    estimator_checks.check_estimator_repr,
    estimator_checks.check_estimator_tags_renamed,
    estimator_checks.check_get_params_invariance,
    estimator_checks.check_mixin_order,
    estimator_checks.check_no_attributes_set_in_init,
    estimator_checks.check_parameters_default_constructible,
    estimator_checks.check_set_params,
    estimator_checks.check_valid_tag_types,
]
THREE_D_ESTIMATORS = [
    AppearanceVariation(),
    SeqLengthModulator(),
    SeqLengthModulator(paper_pipeline(regress__random_state=0), target_recall=0.7),
    FixedSeqLength(),
    FixedSeqLength(5, target_recall=0.9),
    FixedSeqLength(coverage=0.8),
    SeqLengthModulator(coverage=0.8, cv=3),
    QueryAdaptiveLength(),
    QueryAdaptiveLength(0.05, target_recall=0.8),
    QueryAdaptiveLength(coverage=0.9),
    PatchNormalizedThumbnail(),
    PatchNormalizedThumbnail((16, 32), patch_size=8),
    HOGDescriptor(),
    HOGDescriptor((32, 64), orientations=6),
]


@pytest.mark.parametrize("estimator", THREE_D_ESTIMATORS, ids=repr)
@pytest.mark.parametrize("check", DATA_FREE_CHECKS, ids=lambda check: check.__name__)
def test_three_d_estimators_pass_the_data_free_checks(estimator, check):
    check(type(estimator).__name__, estimator)


def all_estimators():
    """Every public estimator class the package defines, found by walking its modules (as
    imbalanced-learn's ``all_estimators``), so that a new one is checked without being listed."""
    found = {}
    for module in pkgutil.walk_packages(skvprseq.__path__, "skvprseq."):
        if module.name.endswith("__main__"):  # importing it runs the command line
            continue
        for name, cls in inspect.getmembers(importlib.import_module(module.name), inspect.isclass):
            public = not name.startswith("_") and not inspect.isabstract(cls)
            if public and issubclass(cls, BaseEstimator) and cls.__module__.startswith("skvprseq"):
                found[name] = cls
    return [found[name] for name in sorted(found)]


def test_every_estimator_is_found():
    names = {cls.__name__ for cls in all_estimators()}
    assert names == {
        "AMIFeatureSelector",
        "AppearanceVariation",
        "FixedSeqLength",
        "HOGDescriptor",
        "PatchNormalizedThumbnail",
        "QueryAdaptiveLength",
        "SeqLengthModulator",
        "SeqLengthRegressor",
    }


@pytest.mark.parametrize("estimator_class", all_estimators(), ids=lambda cls: cls.__name__)
def test_check_param_validation(estimator_class):
    # Every parameter has a constraint, and a value of the wrong type or range is refused at
    # fit by scikit-learn's validator, naming the estimator and the parameter.
    check_param_validation(estimator_class.__name__, estimator_class())
