"""
Quickstart: how long must the sequence be, window by window?
============================================================

A robot matches the last few frames of its camera against an earlier traverse of the same
route. A coarse position prior (bad GPS, odometry) limits the candidates to a window of
reference frames. This example runs the whole method on a small synthetic traverse pair:

1. cut the route into overlapping windows ("chunks") and sweep sequence lengths in each;
2. fit :class:`~skvprseq.SeqLengthModulator` on the first half of the route;
3. on the second half, count the chunks whose Recall@1 meets the target (Sects %) with the
   predicted lengths, and compare with fixed lengths.
"""

# %%
# A synthetic traverse pair
# -------------------------
# :func:`~skvprseq.datasets.make_traverse_pair` drives the same route twice. Some stretches
# of the route are rich and change fast (every frame is distinctive), others are poor and
# change slowly (neighbouring frames look alike); the query traverse also sees changing
# conditions that leave no trace in the reference. So the length a sequence needs varies
# along the route, for reasons partly visible in the reference.
import numpy as np

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.plotting import LengthProfileDisplay, RecallSweepDisplay

pair = make_traverse_pair(n_frames=3000, n_features=256, random_state=0)
target = pair.recommended_target_recall
pair

# %%
# The sweep
# ---------
# Windows of 75 frames every 5 frames, as in the paper. For each window and each length
# ``L = 1, 3, ..., 21``, every query of the window is matched against the window's
# reference frames only, with the mean similarity of ``L`` consecutive frames. The result
# is a recall table: one row per chunk, one column per length.
chunks = sv.make_chunks(len(pair.query), size=75, step=5)
sweep = sv.sequence_sweep(pair.query, pair.reference, pair.ground_truth, chunks, progress=False)
print(sweep)
print("mean Recall@1 per length:", sweep.mean_recall().round(2))

# %%
# Each thin line below is one chunk: its recall as the sequence grows, coloured by the
# smallest length that reaches the target (the dotted line). Some chunks reach it with a
# single frame, some need 21, a few never do. One fixed length cannot serve them all.
RecallSweepDisplay.from_sweep(sweep, target_recall=target)

# %%
# Fit the modulator on the first half of the route
# ------------------------------------------------
# The model reads only the *reference* frames of each window: their appearance variation
# (per-feature standard deviation), the features whose variation is informative about the
# required length, and a small MLP trained to err on the long side. The calibration part
# is the first 50 % of the chunks (the paper's 30 % train + 20 % validation for early
# stopping), the rest is the test part.
train, valid, test = sv.paper_split(len(chunks))
n_calibration = len(train) + len(valid)
windows = chunks.reference_windows(pair.reference)  # a view, nothing copied
X_calibration, Y_calibration = windows[:n_calibration], sweep.recall[:n_calibration]
X_test, Y_test = windows[n_calibration:], sweep.recall[n_calibration:]

modulator = sv.SeqLengthModulator(sv.paper_pipeline(regress__random_state=0), target_recall=target)
modulator.fit(X_calibration, Y_calibration)
predicted = modulator.predict(X_test)
print("predicted lengths on the test chunks:", np.unique(predicted))

# %%
# Sects %: how many test chunks meet the target
# ----------------------------------------------
# ``score`` is Sects %, the paper's metric. The baseline :class:`~skvprseq.FixedSeqLength`
# learns the shortest length whose *mean* recall over the calibration chunks meets the
# target ("Fixed (Train Len)"). Every fixed length gives one point of the operating curve.
fixed = sv.FixedSeqLength(target_recall=target).fit(X_calibration, Y_calibration)
print(f"Ours:  {modulator.score(X_test, Y_test):5.1f} % at median length {np.median(predicted):g}")
print(f"Fixed: {fixed.score(X_test, Y_test):5.1f} % at length {fixed.length_}")
for length in sweep.lengths:
    sects = sv.sects_score(
        Y_test, np.full(len(Y_test), length), lengths=sweep.lengths, target_recall=target
    )
    print(f"  fixed length {length:2d}: {sects:5.1f} %")

# %%
# Along the test route, each bar is a chunk: as high as the recall reached at its predicted
# length and coloured by that length; the thin line (right axis) is the length the chunk
# actually needed. Long sequences are spent where the route needs them.
LengthProfileDisplay.from_estimator(
    modulator, X_test, Y_test, positions=chunks.query_start[n_calibration:]
)

# %%
# Keep the model
# --------------
# :func:`~skvprseq.save_length_rule` writes the fitted modulator as JSON, ``.npz`` and
# safetensors files, which, unlike a pickle, run no code when loaded.
import tempfile

with tempfile.TemporaryDirectory() as folder:
    sv.save_length_rule(modulator, folder)
    loaded = sv.load_length_rule(folder)
print("same predictions after loading:", np.array_equal(loaded.predict(X_test), predicted))
