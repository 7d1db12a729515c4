"""
Real Nordland: the paper's model, the query-adaptive length and the coverage promise
====================================================================================

The Nordland railway route, winter queries against summer references (the first half of the
route, 1788 frames of each season, 64 x 32 pixels; N. Sünderhauf, P. Neubert, P. Protzel, "Are
we there yet?", ICRA 2013 workshop; footage by NRK). The paper's tables use this dataset
family. This example runs the whole protocol on it and compares, on the same test chunks:

- **Ours**, the paper's model: one length per window, predicted from the reference frames;
- **Adaptive (query)**, per query the shortest length whose match is confident enough, its
  evidence summed over the frames of the sequence (:class:`~skvprseq.QueryAdaptiveLength`);
- each of these **calibrated** to meet the target in 80 % of the calibration chunks, with the
  fixed length calibrated the same way;
- the **operating curve** of fixed lengths, against which every method is judged.

``benchmarks/bench_real.py`` prints the same rows for three targets and three seeds.

.. note::

    The Nordland images are not part of the package or of the repository: this example reads
    them from the project's shared data folder next to the repository. Where they are absent
    (a build of this page elsewhere), a **synthetic pair stands in**: the output below then
    starts with "SYNTHETIC STAND-IN", the report and every figure are titled "synthetic
    stand-in", and the numbers quoted in this page's text, which are Nordland's, are not
    those of the output. The user guide's :ref:`adaptive` page keeps the measured Nordland
    numbers.
"""

# %%
# Load the images
# ---------------
# The data live in the project's shared folder, next to the repository; sphinx-gallery runs
# this script from ``examples/``, by hand it may run from the repository root. Without the
# data, a synthetic pair stands in (and the numbers below are then not Nordland's).
from pathlib import Path

import matplotlib.pyplot as plt

import skvprseq as sv
from skvprseq.datasets import load_image_folder, make_traverse_pair
from skvprseq.plotting import LengthProfileDisplay, OperatingCurveDisplay

nordland = next(
    (
        root / ".." / "shared" / "data" / "nordland"
        for root in (Path.cwd().parent, Path.cwd())
        if (root / ".." / "shared" / "data" / "nordland" / "winter").is_dir()
    ),
    None,
)
if nordland is not None:
    describe = sv.PatchNormalizedThumbnail()
    query = describe.fit_transform(load_image_folder(nordland / "winter"))
    reference = describe.fit_transform(load_image_folder(nordland / "summer"))
    ground_truth = sv.ground_truth_from_tolerance(len(query), tolerance=2)
    name = "Nordland half, winter vs summer"
else:
    print(
        "SYNTHETIC STAND-IN: the Nordland images were not found next to the repository, so "
        "a synthetic pair of 1788 frames stands in; every number and figure below is the "
        "synthetic pair's, not Nordland's."
    )
    pair = make_traverse_pair(n_frames=1788, n_features=512, random_state=0)
    query, reference, ground_truth = pair.query, pair.reference, pair.ground_truth
    name = "synthetic stand-in, not Nordland"
print(f"{name}: {query.shape[0]} queries x {query.shape[1]} features")

# %%
# The protocol, with per-query outcomes and a coverage of 80 %
# ------------------------------------------------------------
# ``paper_protocol`` sweeps with ``per_query=True`` (so "Adaptive (query)" is in the table),
# calibrates every method on the first half of the chunks only and reports on the second.
# "vs curve" is Sects % minus the fixed lengths' curve at the method's median length, "at
# mean" the same at its mean length (what the sequences cost). At target 0.7 the coverage of
# 80 % is reachable on the calibration chunks; at 0.8 it is not on this route (at most 73 % of
# the calibration chunks reach 0.8 at any length), and the report would say so.
report = sv.paper_protocol(
    query, reference, ground_truth, target_recall=0.7, coverage=0.8, progress=False, name=name
)
print(report)

# %%
# Every method against the fixed lengths
# --------------------------------------
# Points are the methods; the dashed lines are the adaptive methods' own operating curves,
# swept over their knob (an offset added to Ours' lengths; the query-adaptive threshold).
OperatingCurveDisplay.from_report(report)  # titled with the report's name
plt.show()

# %%
# Where along the route the lengths go
# ------------------------------------
# Ours gives one length per window; the query-adaptive length one per query, so each bar is
# coloured by the median length of the window's queries, and the black line is their mean.
fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), layout="constrained", sharex=True)
LengthProfileDisplay.from_report(report, ax=top, name=f"Ours ({name})")
LengthProfileDisplay.from_report(
    report, method="Adaptive (query)", ax=bottom, name=f"Adaptive ({name})"
)
plt.show()
