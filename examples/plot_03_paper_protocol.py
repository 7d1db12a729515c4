"""
The paper's protocol and its table
==================================

:func:`~skvprseq.paper_protocol` runs the paper's experiment on a traverse pair in one call:
chunks of 75 frames every 5, the sweep of lengths 1 to 21, the required length of every
chunk, a contiguous 30 % / 20 % / 50 % split of the chunk list (train, validation for early
stopping, test), the fit, and the report on the test chunks with the rows of the paper's
Table II, the operating curve and the ablation without feature selection (Table III).

Ours is the paper's pipeline with the loss asymmetry ``gamma = 0.3`` and 3 networks averaged
(see :ref:`report`); ``param_grid=None`` keeps the paper's ``gamma = 0.01``.
"""

# %%
# Run the protocol
# ----------------
import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.plotting import LengthProfileDisplay, OperatingCurveDisplay

pair = make_traverse_pair(n_frames=3000, n_features=256, random_state=2)
report = sv.paper_protocol(
    pair.query,
    pair.reference,
    pair.ground_truth,
    target_recall=pair.recommended_target_recall,
    progress=False,
    name="synthetic pair, seed 2",
)

# %%
# The report
# ----------
# ``print(report)`` gives the table. Sects % is the share of test chunks whose Recall@1 at
# the method's length meets the target; Len is the median length. The rows:
#
# - **No Seq**: single-frame matching inside the same windows;
# - **Ours**: the learned, per-chunk length;
# - **Fixed (Train Len)**: the shortest fixed length whose mean recall over the training
#   chunks meets the target, the practical fixed choice;
# - **Fixed (Match Len)**: the fixed length nearest Ours' median (an oracle comparison: the
#   test set picks it);
# - **Fixed (Match Sects)**: the shortest fixed length that does at least as well as Ours
#   (also an oracle).
#
# Below the table: the ablation, the operating curve (Sects % of every fixed length), and
# the tuning of ``gamma`` on the calibration chunks with each candidate's margin.
print(report)

# %%
# The same report renders as Markdown (``report.to_markdown()``) and as JSON
# (``report.to_json(path)``); single rows are at hand too.
ours = report.row("Ours")
print(f"Ours: {ours.sects:.1f} % of the test chunks at median length {ours.median_length:g}")
print(f"operating curve at that length: {report.curve_at_ours:.1f} %")
print("tuned:", report.tuning["best_params"])

# %%
# The operating curve
# -------------------
# Every fixed length is one point of the blue curve: longer sequences meet the target in
# more chunks, at a higher cost. A method beats fixed lengths when its point (median
# length, Sects %) lies *above* the curve, in the shaded region: it meets the target in more
# chunks than a fixed length of the same median cost. The ablation and Fixed (Train Len)
# are marked too.
OperatingCurveDisplay.from_report(report)

# %%
# The lengths along the route
# ---------------------------
# The paper's Fig. 1 for the test part: the recall each chunk reaches at its predicted
# length (bars, coloured by the length) against the target (dotted), and the length it
# needed (thin line, right axis).
LengthProfileDisplay.from_report(report)
