"""
A grid search on a local Dask cluster
=====================================

A grid search is many independent fits: :class:`~sklearn.model_selection.GridSearchCV` hands
them to joblib, and joblib can hand them to a Dask cluster, from a laptop's cores to a
cluster of machines, with :obj:`joblib.parallel_config` and ``backend="dask"``. Nothing in
the search changes. This example starts a small local cluster of two worker processes,
runs a search of ``gamma`` on it, and checks that it finds exactly what the same search
finds in this process: :class:`~skvprseq.SeqLengthRegressor` seeds its networks from its own
generators, never from torch's global one, so a fit gives the same network wherever it
runs.

When you run this file as a script, put the cluster part under
``if __name__ == "__main__":``: the worker processes start by importing the main script,
and would start clusters of their own otherwise.
"""
# sphinx_gallery_parallel = False

# %%
# The data and the search
# -----------------------
import time

import joblib
import numpy as np
from distributed import Client, LocalCluster
from sklearn.model_selection import GridSearchCV

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.plotting import OperatingCurveDisplay

pair = make_traverse_pair(n_frames=3000, n_features=256, random_state=4)
chunks = sv.make_chunks(len(pair.query), size=75, step=5)
sweep = sv.sequence_sweep(pair.query, pair.reference, pair.ground_truth, chunks, progress=False)
variation = sv.AppearanceVariation().fit_transform(chunks.reference_windows(pair.reference))
n_calibration = sum(len(part) for part in sv.paper_split(len(chunks))[:2])
X, Y = variation[:n_calibration], sweep.recall[:n_calibration]


def make_search(n_jobs):
    return GridSearchCV(
        sv.SeqLengthModulator(sv.paper_pipeline(regress__random_state=0)[1:], target_recall=0.8),
        {"estimator__regress__gamma": [0.01, 0.1, 0.3, 1.0]},
        scoring={"margin": sv.operating_margin_scorer, "sects": sv.sects_scorer},
        refit="margin",
        cv=sv.BlockedKFold(3, gap=sv.chunk_gap(chunks)),
        n_jobs=n_jobs,
    )


# %%
# On the cluster
# --------------
# Two worker processes with one thread each (the regressor trains with one torch thread:
# networks this small gain nothing from more), the dashboard on a free port (not 8787, which
# another cluster may hold). ``n_jobs=-1`` lets joblib use every worker. The ``with`` blocks
# close the client and the cluster at the end.
with (
    LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster,
    Client(cluster) as client,
):
    print(client)
    start = time.perf_counter()
    with joblib.parallel_config(backend="dask"):
        on_dask = make_search(n_jobs=-1).fit(X, Y)
    n_fits = len(on_dask.cv_results_["params"]) * on_dask.n_splits_
    print(f"{n_fits} fits on Dask: {time.perf_counter() - start:.1f} s")

# %%
# The same search in this process
# -------------------------------
start = time.perf_counter()
local = make_search(n_jobs=1).fit(X, Y)
print(f"the same fits here, one after the other: {time.perf_counter() - start:.1f} s")

print("gamma   margin on Dask   margin here")
for i, params in enumerate(local.cv_results_["params"]):
    gamma = params["estimator__regress__gamma"]
    dask_margin = on_dask.cv_results_["mean_test_margin"][i]
    print(f"{gamma:5.2f}  {dask_margin:+14.2f}  {local.cv_results_['mean_test_margin'][i]:+12.2f}")
print(
    "same scores:",
    np.array_equal(on_dask.cv_results_["mean_test_margin"], local.cv_results_["mean_test_margin"]),
)
print("best:", on_dask.best_params_, local.best_params_)

# %%
# The search refits the best candidate on all calibration chunks (``refit="margin"``); on
# the test chunks it lands here against the fixed lengths:
X_test, Y_test = variation[n_calibration:], sweep.recall[n_calibration:]
best = on_dask.best_estimator_
OperatingCurveDisplay.from_predictions(
    sweep.lengths,
    100 * (Y_test >= 0.8).mean(axis=0),
    ours=(np.median(best.predict(X_test)), best.score(X_test, Y_test)),
)

# %%
# The scores agree to the last digit, so a search can move to a cluster without changing its
# result. On two cores the cluster is not faster: starting the workers and shipping the data
# cost about as much as the fits save. The gain comes with more workers than the machine
# running the notebook has cores, or with searches of hundreds of fits.
