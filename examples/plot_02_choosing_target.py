"""
Choosing the target recall from the sweep
=========================================

The method needs a target Recall@1: the performance each window of the route should reach.
The paper chooses it per dataset by looking at the sweep (its Fig. 2a): a level that the
majority of chunks can reach at some sequence length. Too low a target is met everywhere
with a single frame; too high a target is met almost nowhere, and every chunk is then
labelled with its best length instead. This example draws the sweep, tabulates a few
candidate targets, and shows the lengths two of them require (Fig. 2b).

The command line does the same on your own data::

    skvprseq sweep --query query.npy --reference reference.npy --tolerance 2 --target-recall 0.7
"""

# %%
# The sweep of a harder traverse pair
# -----------------------------------
import matplotlib.pyplot as plt
import numpy as np

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.plotting import RecallSweepDisplay, RequiredLengthDisplay

pair = make_traverse_pair(n_frames=3000, n_features=256, difficulty="hard", random_state=1)
chunks = sv.make_chunks(len(pair.query), size=75, step=5)
sweep = sv.sequence_sweep(pair.query, pair.reference, pair.ground_truth, chunks, progress=False)

# %%
# Without a target, the lines are coloured by where the chunk lies along the route. The
# bold line is the mean over all chunks: it keeps rising with the length, but the spread
# around it is wide: the early part of the route (dark lines) is much harder than the rest,
# and a few chunks even lose recall when the sequence grows.
RecallSweepDisplay.from_sweep(sweep)

# %%
# A table of candidate targets
# ----------------------------
# For each target: the share of chunks that meet it with a single frame, the share that
# meet it at *some* length (the best any length-choosing method can do), and the median
# required length (:meth:`~skvprseq.SweepResult.required_lengths`).
print("target  at L=1  at some L  median required length")
for candidate in (0.5, 0.6, 0.7, 0.8, 0.9):
    meets = sweep.recall >= candidate
    required = sweep.required_lengths(candidate)
    at_one, at_some = 100 * meets[:, 0].mean(), 100 * meets.any(axis=1).mean()
    print(f"{candidate:6.1f}  {at_one:5.1f} %  {at_some:7.1f} %  {np.median(required):g}")

# %%
# A useful target is one that most chunks can reach at some length, but that a single
# frame does not give: on this pair, about 0.8. Coloured by the length each chunk needs for
# that target, the sweep shows which chunks are easy (dark) and which need long sequences
# (yellow).
RecallSweepDisplay.from_sweep(sweep, target_recall=0.8)

# %%
# The required lengths along the route
# ------------------------------------
# For each chunk, the smallest length that meets the target (or, where none does, the
# length with the best recall). They follow the stretches of the route: poor, slowly
# changing stretches need long sequences. Compared with 0.6, the target 0.8 needs longer
# sequences on the hard stretches and more than one frame on many easy ones.
fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True, layout="constrained")
for ax, candidate in zip(axes, (0.6, 0.8)):
    RequiredLengthDisplay.from_sweep(sweep, target_recall=candidate, ax=ax)
axes[0].set_xlabel("")
