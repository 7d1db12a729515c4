"""Batched AMI feature selection against scikit-learn's per-feature AMI, in the same run.

For each shape (chunks x features, float32 uniform X, y random odd lengths 1..21) it times

- ``AMIFeatureSelector(n_bins=10).fit(X, y)``: binning and scoring, end to end;
- the baseline: ``KBinsDiscretizer(n_bins=10, encode="ordinal", strategy="quantile")`` then
  ``adjusted_mutual_info_score(codes[:, j], y)`` for every feature;
- the scoring alone on the same codes, batched against the per-feature loop;

checks that scores (to 1e-9) and codes are equal, and prints the ratios.

Run: ``python benchmarks/bench_feature_selection.py``
"""

import time
import warnings

import numpy as np
from sklearn.metrics import adjusted_mutual_info_score
from sklearn.preprocessing import KBinsDiscretizer

from skvprseq import AMIFeatureSelector
from skvprseq.model._ami import _adjusted_mutual_info_scores, _quantile_codes


def best_of(repeats, function):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def bench(n_chunks, n_features, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.random((n_chunks, n_features), dtype=np.float32)
    y = rng.integers(0, 11, size=n_chunks) * 2 + 1

    t_fit, selector = best_of(3, lambda: AMIFeatureSelector(n_bins=10).fit(X, y))
    t_codes, codes = best_of(3, lambda: _quantile_codes(X, 10))
    _, labels = np.unique(y, return_inverse=True)
    t_scores, scores = best_of(3, lambda: _adjusted_mutual_info_scores(codes, labels))

    start = time.perf_counter()
    reference_codes = KBinsDiscretizer(
        n_bins=10, encode="ordinal", strategy="quantile"
    ).fit_transform(X)
    t_kbins = time.perf_counter() - start
    start = time.perf_counter()
    reference = np.array(
        [adjusted_mutual_info_score(reference_codes[:, j], y) for j in range(n_features)]
    )
    t_loop = time.perf_counter() - start

    assert np.array_equal(codes, reference_codes.T), "codes differ from KBinsDiscretizer"
    diff = np.abs(selector.scores_ - reference).max()
    assert diff <= 1e-9, f"scores differ from scikit-learn by {diff:.2e}"
    assert np.abs(scores - reference).max() <= 1e-9

    print(f"{n_chunks} chunks x {n_features} features (max |score diff| {diff:.1e})")
    print(f"  AMIFeatureSelector.fit            {t_fit:8.3f} s")
    print(f"    of which binning                {t_codes:8.3f} s")
    print(f"    of which batched AMI            {t_scores:8.3f} s")
    print(f"  KBinsDiscretizer.fit_transform    {t_kbins:8.3f} s")
    print(f"  adjusted_mutual_info_score loop   {t_loop:8.3f} s")
    print(f"  end to end  (KBins + loop) / fit  {(t_kbins + t_loop) / t_fit:8.1f} x")
    print(f"  loop alone  (loop) / fit          {t_loop / t_fit:8.1f} x")
    print(f"  same codes  (loop) / batched AMI  {t_loop / t_scores:8.1f} x")


if __name__ == "__main__":
    with warnings.catch_warnings():
        # Random X carries no signal: the selector warns that it keeps only the best feature.
        warnings.simplefilter("ignore", UserWarning)
        for shape in [(711, 4096), (2370, 4096)]:
            bench(*shape)
