"""A search on a Dask cluster of worker processes gives the results of a sequential one."""

import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV

from skvprseq import (
    BlockedKFold,
    SeqLengthModulator,
    most_sects_then_shortest,
    neg_median_length_scorer,
    paper_pipeline,
    sects_scorer,
)

joblib = pytest.importorskip("joblib")
distributed = pytest.importorskip("dask.distributed")


def _search(**kwargs):
    model = paper_pipeline(
        select__alpha=0.0,
        regress__hidden_layer_sizes=(16,),
        regress__max_epochs=15,
        regress__random_state=0,
    )
    return GridSearchCV(
        SeqLengthModulator(model, target_recall=0.6),
        {"estimator__regress__beta": [1.0, 2.0], "estimator__regress__gamma": [0.01, 0.3]},
        scoring={"sects": sects_scorer, "median_length": neg_median_length_scorer},
        refit=most_sects_then_shortest,
        cv=BlockedKFold(3, gap=2),
        **kwargs,
    )


@pytest.mark.slow
def test_grid_search_on_a_local_cluster_matches_sequential():
    rng = np.random.default_rng(0)
    windows = rng.standard_normal((90, 10, 8)).astype(np.float32)
    spread = np.linspace(0.3, 3.0, 90)
    windows[:, :, :3] *= spread[:, None, None]
    # Recall rises with the length, more slowly where the windows vary more.
    Y = 1 - np.exp(-np.arange(1, 22, 2)[None, :] / (2 + 4 * spread[:, None]))
    Y = np.clip(Y + rng.normal(0, 0.03, Y.shape), 0, 1)

    sequential = _search(n_jobs=1).fit(windows, Y)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster),
        joblib.parallel_config(backend="dask"),
    ):
        on_dask = _search(n_jobs=-1).fit(windows, Y)

    for key in sequential.cv_results_:
        if key.startswith(("split", "mean_test", "std_test", "rank_test")):
            np.testing.assert_array_equal(on_dask.cv_results_[key], sequential.cv_results_[key])
    assert on_dask.best_index_ == sequential.best_index_
    np.testing.assert_array_equal(on_dask.predict(windows), sequential.predict(windows))
    # The candidates differ, so the comparison is not between constant scores.
    assert len(set(sequential.cv_results_["mean_test_sects"])) > 1
