"""
Tuning alpha, beta and gamma with GridSearchCV
==============================================

:class:`~skvprseq.SeqLengthModulator` is a scikit-learn meta-estimator, so
:class:`~sklearn.model_selection.GridSearchCV` tunes the paper's pipeline inside it with the
usual double-underscore names: ``estimator__select__alpha`` (the AMI threshold),
``estimator__regress__beta`` and ``estimator__regress__gamma`` (the slopes of the loss for
under- and over-prediction). Three things need care:

- **the folds**: consecutive chunks overlap (75-frame windows every 5 frames share 70
  frames), so a shuffled K-fold puts near-copies of every test chunk into training. Use
  :class:`~skvprseq.BlockedKFold` with ``gap=chunk_gap(chunks)``;
- **the criterion**: Sects % alone rewards long sequences;
  :func:`~skvprseq.most_sects_then_shortest` breaks ties by the median length,
  :func:`~skvprseq.operating_margin_scorer` measures the trade-off against fixed lengths;
- **the cost**: the appearance variation does not depend on any parameter; compute it once.
"""

# %%
# Data, and the variation computed once
# -------------------------------------
# :class:`~skvprseq.AppearanceVariation` is stateless, so it can run once on all windows;
# the search then tunes ``paper_pipeline()[1:]`` (selection, scaling, regressor) on the 2-D
# variation. (``paper_pipeline(memory="cache")`` caches it instead, but still hands every
# fold a copy of its windows.)
import numpy as np
from sklearn.model_selection import GridSearchCV, KFold, cross_validate

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.plotting import OperatingCurveDisplay

pair = make_traverse_pair(n_frames=3000, n_features=512, random_state=4)
target = 0.8
chunks = sv.make_chunks(len(pair.query), size=75, step=5)
sweep = sv.sequence_sweep(pair.query, pair.reference, pair.ground_truth, chunks, progress=False)
variation = sv.AppearanceVariation().fit_transform(chunks.reference_windows(pair.reference))

train, valid, test = sv.paper_split(len(chunks))
n_calibration = len(train) + len(valid)
X_calibration, Y_calibration = variation[:n_calibration], sweep.recall[:n_calibration]
X_test, Y_test = variation[n_calibration:], sweep.recall[n_calibration:]

model = sv.SeqLengthModulator(sv.paper_pipeline(regress__random_state=0)[1:], target_recall=target)
scoring = {
    "sects": sv.sects_scorer,
    "median_length": sv.neg_median_length_scorer,
    "margin": sv.operating_margin_scorer,
}

# %%
# Why shuffled K-fold leaks
# -------------------------
# The same model, scored by cross-validation on the calibration chunks with shuffled
# K-fold, with contiguous folds, and with contiguous folds that also leave out the
# ``chunk_gap(chunks)`` chunks on each side of the test block (14 here: the chunks that share
# frames with it). The margin is Sects % minus the operating curve of fixed lengths at the
# same median length: the figure that says whether learning the length pays.
gap = sv.chunk_gap(chunks)
for name, cv in [
    ("shuffled KFold", KFold(5, shuffle=True, random_state=0)),
    ("BlockedKFold, no gap", sv.BlockedKFold(5)),
    (f"BlockedKFold, gap={gap}", sv.BlockedKFold(5, gap=gap)),
]:
    scores = cross_validate(model, X_calibration, Y_calibration, cv=cv, scoring=scoring)
    print(
        f"{name:22s} Sects {scores['test_sects'].mean():5.1f} %, "
        f"margin {scores['test_margin'].mean():+5.1f} points"
    )

# %%
# The shuffled folds report a margin far above the blocked ones: each of their test chunks
# has its overlapping neighbours in training, so the network partly recalls answers instead
# of predicting them. The blocked folds with the gap are the honest estimate.
#
# The grid search
# ---------------
# ``refit=most_sects_then_shortest`` refits the candidate with the best mean Sects %,
# breaking ties by the shortest median length. Only the ratio ``gamma / beta`` matters much
# here: Adam's steps barely change when the loss is multiplied by a constant, so ``beta``
# stays at 1 and ``gamma`` moves.
param_grid = {
    "estimator__select__alpha": [0.05, 0.2],
    "estimator__regress__beta": [1.0],
    "estimator__regress__gamma": [0.01, 0.1, 1.0],
}
search = GridSearchCV(
    model,
    param_grid,
    scoring=scoring,
    refit=sv.most_sects_then_shortest,
    cv=sv.BlockedKFold(5, gap=gap),
)
search.fit(X_calibration, Y_calibration)

results = search.cv_results_
print("alpha  gamma   Sects %  median length  margin")
for i, params in enumerate(results["params"]):
    print(
        f"{params['estimator__select__alpha']:5.2f}  {params['estimator__regress__gamma']:5.2f}"
        f"  {results['mean_test_sects'][i]:7.1f}  {-results['mean_test_median_length'][i]:13.1f}"
        f"  {results['mean_test_margin'][i]:+6.1f}"
    )
print("refit:", search.best_params_)

# %%
# A small ``gamma`` makes over-prediction nearly free: the network predicts long sequences
# and Sects % is high, but so is the median length. ``gamma = 1`` (a symmetric loss)
# predicts shorter sequences and misses the target more often. Sects % therefore prefers a
# small ``gamma``, whatever it costs in length; the margin measures whether the lengths are
# well *placed*, which a fixed length cannot do. The choice by the largest margin, for
# comparison:
by_margin = results["params"][int(np.argmax(results["mean_test_margin"]))]
print("largest margin:", by_margin)

# %%
# On the held-out test chunks
# ---------------------------
# With a callable ``refit`` and several scorers, ``GridSearchCV.score`` is not defined
# (scikit-learn cannot tell which scorer the callable stands for): score the refitted model,
# or call the scorers on the search.
points = {}
for name, estimator in [
    ("most Sects, then shortest", search.best_estimator_),
    ("largest margin", model.set_params(**by_margin).fit(X_calibration, Y_calibration)),
]:
    sects = sv.sects_scorer(estimator, X_test, Y_test)
    median = -sv.neg_median_length_scorer(estimator, X_test, Y_test)
    margin = sv.operating_margin_scorer(estimator, X_test, Y_test)
    points[name] = (median, sects)
    print(f"{name:26s} {sects:5.1f} % at median length {median:g}, margin {margin:+.1f}")

# %%
# The two choices against the operating curve of the test chunks, the Sects % of every
# fixed length:
fixed_sects = 100 * (Y_test >= target).mean(axis=0)
OperatingCurveDisplay.from_predictions(
    sweep.lengths,
    fixed_sects,
    ours=points["largest margin"],
    others={"most Sects, then shortest": points["most Sects, then shortest"]},
)

# %%
# The test chunks are the judge: a positive margin there means the learned lengths beat
# every fixed length of the same median cost. :func:`~skvprseq.paper_protocol` tunes
# ``gamma`` by this margin for that reason
# (:ref:`sphx_glr_auto_examples_plot_03_paper_protocol.py`).
