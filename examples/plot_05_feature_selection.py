"""
The feature-selection ablation
==============================

The paper keeps only the appearance-variation features whose adjusted mutual information
(AMI) with the required length exceeds ``alpha = 0.125`` (its Fig. 3a), and shows that
removing this step usually hurts (its Table III). This example fits the model with and
without the selection on a pair where, by construction, only half of the descriptor's
channels follow the place (:func:`~skvprseq.datasets.make_traverse_pair` records which), the
others being clutter whose variation changes along the route for unrelated reasons.
"""

# %%
# Variation, required lengths and AMI scores
# ------------------------------------------
import matplotlib.pyplot as plt
import numpy as np
from scipy.stats import spearmanr

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.plotting import AMIScoresDisplay

pair = make_traverse_pair(n_frames=3000, n_features=512, random_state=5)
target = 0.8
chunks = sv.make_chunks(len(pair.query), size=75, step=5)
sweep = sv.sequence_sweep(pair.query, pair.reference, pair.ground_truth, chunks, progress=False)
variation = sv.AppearanceVariation().fit_transform(chunks.reference_windows(pair.reference))
required = sweep.required_lengths(target)

train, valid, test = sv.paper_split(len(chunks))
calibration = slice(0, len(train) + len(valid))
testing = slice(len(train) + len(valid), None)

selector = sv.AMIFeatureSelector(alpha=0.125).fit(variation[calibration], required[calibration])
print(f"{selector.get_support().sum()} of {variation.shape[1]} features pass alpha=0.125")

# %%
# Each bar is one feature's AMI score with the required length, sorted; the selected ones
# (above the dashed threshold) are highlighted. Scores are computed on quantile bins of each
# feature (10 by default): on raw continuous values every chunk would be its own cluster
# and every score would be ~0 (see :ref:`model`).
AMIScoresDisplay.from_estimator(selector)

# %%
# The synthetic pair knows which features carry place structure. Their scores are higher
# on the whole, but the distributions overlap: on a calibration route of a few hundred
# chunks, clutter whose activity changes from stretch to stretch can line up with the
# required length by chance, and a threshold keeps some of it.
fig, ax = plt.subplots(layout="constrained")
bins = np.linspace(selector.scores_.min(), selector.scores_.max(), 40)
for kind in ("place", "dynamic", "misleading"):
    ax.hist(selector.scores_[pair.feature_kind == kind], bins=bins, alpha=0.6, label=kind)
ax.axvline(selector.alpha, color="black", linestyle="--", label="alpha = 0.125")
ax.set(xlabel="AMI score with the required length", ylabel="features")
ax.legend(title="feature kind")

# %%
# With and without the selection
# ------------------------------
# Three variants of the pipeline, all on the precomputed variation: the paper's threshold,
# a stricter one, and the ablation (``select="passthrough"``). On the test chunks: Sects %,
# the median length, the margin above the fixed-length operating curve, and the rank
# correlation of the raw predictions with the lengths the chunks needed. A network this
# small trained on a few hundred chunks varies from seed to seed, so each variant is fitted
# with three seeds and the table shows the mean and the range.
variants = {
    "alpha = 0.125": {"estimator__select__alpha": 0.125},
    "alpha = 0.2": {"estimator__select__alpha": 0.2},
    "no selection": {"estimator__select": "passthrough"},
}
X_test, Y_test = variation[testing], sweep.recall[testing]


def evaluate(params, seed):
    model = sv.SeqLengthModulator(sv.paper_pipeline()[1:], target_recall=target)
    model.set_params(estimator__regress__random_state=seed, **params)
    model.fit(variation[calibration], sweep.recall[calibration])
    correlation = spearmanr(model.estimator_.predict(X_test), required[testing]).statistic
    return (
        model.score(X_test, Y_test),
        np.median(model.predict(X_test)),
        sv.operating_margin_scorer(model, X_test, Y_test),
        correlation,
    )


print(f"{'variant':13s}  {'Sects %':19s}  {'median':13s}  {'margin':19s}  Spearman")
for name, params in variants.items():
    runs = np.array([evaluate(params, seed) for seed in range(3)])
    cells = [
        f"{mean:{spec}} ({low:{spec}} to {high:{spec}})"
        for mean, low, high, spec in zip(
            runs.mean(axis=0), runs.min(axis=0), runs.max(axis=0), ["4.1f", "2.0f", "+4.1f", "4.2f"]
        )
    ]
    print(f"{name:13s}  " + "  ".join(cells))

# %%
# Read the table by columns. The correlation says how well each variant *orders* the test
# chunks by the length they need; Sects % and the median length say what that buys at the
# paper's ``gamma = 0.01``, which pushes every variant towards long sequences; the margin
# says whether the lengths beat fixed lengths of the same median cost. The ranges are as
# wide as some of the differences: on a calibration route this short, compare variants over
# several seeds (and several routes) before concluding. The protocol's report repeats this
# comparison as its "Ablation (Table III)" block
# (:ref:`sphx_glr_auto_examples_plot_03_paper_protocol.py`), and ``alpha`` can be tuned like
# any other parameter (:ref:`sphx_glr_auto_examples_plot_04_grid_search.py`).
