"""
The operating curve and generalization to another traverse pair
================================================================

A model calibrated on one route has to work on another, or under other query conditions.
The paper tests this by fitting on one dataset and testing on another (its Table IV) and
by marking, on the operating curve of RobotCar Dusk, a model trained on RobotCar Overcast.
:func:`~skvprseq.transfer_protocol` does the same: it takes the models of a report, does not
refit them, and scores them on the test part of another pair.

Here the two pairs share their route and their reference traverse, and differ in the
query: medium conditions in one, hard ones (more noise, a stronger change of appearance) in
the other, as the paper's Overcast and Dusk queries share a sunny reference. The target
Recall@1 is the same for both. (Two values of ``random_state`` would give two routes *and*
two descriptor layouts: :func:`~skvprseq.datasets.make_traverse_pair` draws which feature
sees what from the seed, so a model would not transfer between them any more than between
two feature extractors.)
"""

# %%
# The paper's protocol on both pairs
# ----------------------------------
import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.plotting import OperatingCurveDisplay

target = 0.7
pairs = {
    difficulty: make_traverse_pair(
        n_frames=3000, n_features=256, difficulty=difficulty, random_state=4
    )
    for difficulty in ("medium", "hard")
}
sweeps, windows, reports = {}, {}, {}
for name, pair in pairs.items():
    chunks = sv.make_chunks(len(pair.query), size=75, step=5)
    sweeps[name] = sv.sequence_sweep(
        pair.query, pair.reference, pair.ground_truth, chunks, progress=False
    )
    windows[name] = chunks.reference_windows(pair.reference)
    reports[name] = sv.protocol_from_sweep(
        sweeps[name], windows[name], target_recall=target, progress=False, name=f"{name} query"
    )
print(reports["hard"])

# %%
# Train on one, test on the other (Table IV)
# ------------------------------------------
# The diagonal is each route's own protocol; off the diagonal, the models of one route's
# report are tested on the other route's test chunks.
transfers = {
    (train, test): reports[train]
    if train == test
    else sv.transfer_protocol(
        reports[train], sweeps[test], windows[test], name=f"{train} -> {test}"
    )
    for train in pairs
    for test in pairs
}
print("train \\ test   medium            hard")
for train in pairs:
    cells = []
    for test in pairs:
        ours = transfers[train, test].row("Ours")
        cells.append(f"{ours.sects:5.1f} % at {ours.median_length:2g}")
    print(f"{train:6s}         " + "     ".join(cells))

# %%
# The operating curve of the hard query
# -------------------------------------
# The hard query's fixed lengths form the curve. Ours calibrated on it is the star; the
# model calibrated on the medium query and tested on the hard one is an extra point. Above
# the curve, it would still beat every fixed length of the same median cost under
# conditions it was not calibrated for, as the paper's Overcast model does on Dusk.
transferred = transfers["medium", "hard"].row("Ours")
OperatingCurveDisplay.from_report(
    reports["hard"],
    others={"Ours calibrated on the medium query": (transferred.median_length, transferred.sects)},
)

# %%
# How to read it
# --------------
# Both models see the same reference windows, so on the hard query's test chunks they
# differ only in what they learned from their calibration chunks. Here the model calibrated
# under the milder conditions lands close to the hard query's own model, above the curve:
# the stretches that need long sequences are the same on both days, and the appearance
# variation of the reference shows them. A *fixed* length learned under the milder
# conditions does not transfer as well: the transferred report keeps the medium query's
# Fixed (Train Len), a short length that fails on the hard query's harsh stretches.
print(transfers["medium", "hard"])
