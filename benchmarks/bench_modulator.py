"""Time to fit the paper's model on Nordland-size calibration data, and to tune it.

Data: a 5995-frame x 4096-feature float32 traverse pair (a random walk whose rate of appearance
change varies along the route; a quarter of the features carry it, the rest are noise; the query
adds noise), cut into 1185 chunks of 75 frames every 5 (the size of one Nordland split of
Table I), recall table from :func:`sequence_sweep`, target Recall@1 0.7.

1. One ``SeqLengthModulator().fit(windows, Y)``, the paper's pipeline with the default
   regressor, from the zero-copy window view (target: well under a minute). Baseline in the
   same run: scikit-learn's ``MLPRegressor`` with the same layers, Adam, learning rate and batch
   size, trained for as many epochs on the same selected, scaled features (time per epoch).
2. A 3 x 3 x 3 grid search (alpha, beta, gamma) with 3 ``BlockedKFold`` folds (gap 14), with the
   appearance variation precomputed once, as the docs recommend. Baseline in the same run: the
   same search on the raw windows (the variation recomputed and the windows copied for every
   fit), timed on its first candidate and reported per fit.

Run: ``python benchmarks/bench_modulator.py [--n-jobs N]``.
"""

import argparse
import time
import warnings

import numpy as np
from scipy.ndimage import gaussian_filter1d
from sklearn.model_selection import GridSearchCV
from sklearn.neural_network import MLPRegressor

import skvprseq as sv

N_FRAMES, N_FEATURES, INFORMATIVE = 5995, 4096, 1024
TARGET = 0.7


def varying_random_walk(n_frames, n_features, informative, seed=0):
    """Reference: a random walk whose step size varies smoothly along the route (informative
    features) plus noise features; query: the same route with noise of varying strength."""
    rng = np.random.default_rng(seed)

    def profile(low, high):
        z = gaussian_filter1d(rng.standard_normal(n_frames), 50)
        return low + (high - low) * (z - z.min()) / (z.max() - z.min())

    speed, noise = profile(0.05, 1.0), profile(0.5, 3.0)
    reference = rng.standard_normal((n_frames, n_features), dtype=np.float32)
    steps = rng.standard_normal((n_frames, informative), dtype=np.float32) * 0.35
    reference[:, :informative] = np.cumsum(steps * speed[:, None].astype(np.float32), axis=0)
    reference -= reference.mean(axis=0)
    query = rng.standard_normal((n_frames, n_features), dtype=np.float32)
    scale = (0.35 * reference[:, :informative].std() * noise[:, None]).astype(np.float32)
    query[:, :informative] = reference[:, :informative] + scale * rng.standard_normal(
        (n_frames, informative), dtype=np.float32
    )
    return query, reference


def seconds(function, *args, **kwargs):
    start = time.perf_counter()
    result = function(*args, **kwargs)
    return time.perf_counter() - start, result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-jobs", type=int, default=1, help="parallel fits in the search")
    n_jobs = parser.parse_args().n_jobs
    warnings.filterwarnings("ignore", message="no feature has an AMI score")

    t_data, (query, reference) = seconds(varying_random_walk, N_FRAMES, N_FEATURES, INFORMATIVE)
    chunks = sv.make_chunks(N_FRAMES, size=75, step=5)
    ground_truth = sv.ground_truth_from_tolerance(N_FRAMES, tolerance=2)
    t_sweep, sweep = seconds(
        sv.sequence_sweep, query, reference, ground_truth, chunks, progress=False
    )
    windows, Y = chunks.reference_windows(reference), sweep.recall
    required = sweep.required_lengths(TARGET)
    print(
        f"data: {N_FRAMES} x {N_FEATURES} float32 pair in {t_data:.1f} s; {len(chunks)} chunks "
        f"{windows.shape}; sweep {t_sweep:.1f} s; required lengths at {TARGET}: "
        f"{np.bincount(required, minlength=22)[1::2].tolist()}"
    )

    # 1. One fit of the paper's model.
    t_fit, modulator = seconds(
        sv.SeqLengthModulator(sv.paper_pipeline(regress__random_state=0), target_recall=TARGET).fit,
        windows,
        Y,
    )
    pipeline = modulator.estimator_
    regress = pipeline["regress"]
    t_variation, variation = seconds(sv.AppearanceVariation().fit_transform, windows)
    features = pipeline["scale"].transform(pipeline["select"].transform(variation))
    t_epochs = sum(epoch["dur"] for epoch in regress.net_.history)
    baseline = MLPRegressor(
        hidden_layer_sizes=(128, 128, 128),
        batch_size=32,
        learning_rate_init=regress.lr,
        max_iter=regress.n_iter_,
        tol=0.0,
        n_iter_no_change=regress.n_iter_ + 1,
        random_state=0,
    )
    n_train = len(required) - int(np.ceil(regress.validation_fraction * len(required)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t_sklearn, _ = seconds(baseline.fit, features[:n_train], required[:n_train])
    print(
        f"\n1. SeqLengthModulator fit: {t_fit:.1f} s (target < 60 s); "
        f"{pipeline['select'].get_support().sum()} of {N_FEATURES} features selected, "
        f"{regress.n_iter_} epochs; variation alone {t_variation:.2f} s"
    )
    print(
        f"   training {t_epochs / regress.n_iter_ * 1e3:.0f} ms/epoch (skorch, with validation) "
        f"vs {t_sklearn / regress.n_iter_ * 1e3:.0f} ms/epoch (sklearn MLPRegressor, same "
        f"layers, batch, lr): ratio {t_epochs / t_sklearn:.2f}"
    )

    # 2. The 3 x 3 x 3 search, 3 blocked folds.
    grid = {
        "estimator__select__alpha": [0.05, 0.125, 0.2],
        "estimator__regress__beta": [0.5, 1.0, 2.0],
        "estimator__regress__gamma": [0.01, 0.1, 0.5],
    }
    scoring = {"sects": sv.sects_scorer, "median_length": sv.neg_median_length_scorer}
    cv = sv.BlockedKFold(3, gap=sv.chunk_gap(chunks))

    def search(model, param_grid):
        return GridSearchCV(
            sv.SeqLengthModulator(model, target_recall=TARGET),
            param_grid,
            scoring=scoring,
            refit=sv.most_sects_then_shortest,
            cv=cv,
            n_jobs=n_jobs,
        )

    precomputed = sv.paper_pipeline(regress__random_state=0)[1:]
    t_search, result = seconds(search(precomputed, grid).fit, variation, Y)
    n_fits = 27 * 3
    first = {key: values[:1] for key, values in grid.items()}
    t_raw, raw = seconds(search(sv.paper_pipeline(regress__random_state=0), first).fit, windows, Y)
    t_pre1, pre1 = seconds(search(precomputed, first).fit, variation, Y)
    same = np.array_equal(
        raw.cv_results_["split0_test_sects"], pre1.cv_results_["split0_test_sects"]
    )
    best = result.best_params_
    print(
        f"\n2. 3 x 3 x 3 grid x 3 folds ({n_fits} fits + refit, n_jobs={n_jobs}) on the "
        f"precomputed variation: {t_search:.1f} s, {t_search / (n_fits + 1):.2f} s per fit "
        f"(+ {t_variation:.2f} s once for the variation)"
    )
    print(
        f"   one candidate on raw windows: {t_raw:.1f} s vs {t_pre1:.1f} s precomputed "
        f"({t_raw / 4:.2f} vs {t_pre1 / 4:.2f} s per fit, ratio {t_raw / t_pre1:.2f}); "
        f"same scores: {same}"
    )
    print(
        f"   best: alpha={best['estimator__select__alpha']}, "
        f"beta={best['estimator__regress__beta']}, gamma={best['estimator__regress__gamma']}: "
        f"Sects {result.cv_results_['mean_test_sects'][result.best_index_]:.1f} %, median length "
        f"{-result.cv_results_['mean_test_median_length'][result.best_index_]:.1f}"
    )


if __name__ == "__main__":
    main()
