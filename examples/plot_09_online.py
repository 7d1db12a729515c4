"""
Online localization on the Nordland railway
===========================================

A robot cannot wait for the frames after the current one: it localizes each new camera frame
as it arrives, from the frames seen so far, inside the window of reference frames its coarse
position prior allows. :class:`~skvprseq.OnlineLocalizer` does that with *trailing* sequences
and a length chosen per frame; here the length comes from a
:class:`~skvprseq.QueryAdaptiveLength` calibrated on the first half of the route, and the
winter traverse of the Nordland railway is streamed frame by frame against the summer one
(see :ref:`online`).

The same run from the command line, after ``save_localizer(localizer, "nordland-model")``::

    skvprseq localize --model nordland-model --query-images nordland/winter \\
        --reference-images nordland/summer --window 75 --tolerance 2 --out nordland-online
"""

# %%
# The traverses
# -------------
# The data live in the project's shared folder, next to the repository (tried from
# ``examples/`` and from the repository root). Without them, the synthetic pair of
# :func:`~skvprseq.datasets.make_traverse_pair` stands in, of the same size.
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import skvprseq as sv
from skvprseq.datasets import load_image_folder, make_traverse_pair

candidates = [Path.cwd().parent, Path.cwd()]
nordland = next(
    (
        root / ".." / "shared" / "data" / "nordland"
        for root in candidates
        if (root / ".." / "shared" / "data" / "nordland" / "winter").is_dir()
    ),
    None,
)
if nordland is not None:
    describe = sv.PatchNormalizedThumbnail(thumbnail_shape=(32, 64), patch_size=4)
    query = describe.fit_transform(load_image_folder(nordland / "winter"))
    reference = describe.fit_transform(load_image_folder(nordland / "summer"))
    name = "Nordland, winter against summer"
else:
    print("The Nordland data were not found next to the repository; using a synthetic pair.")
    pair = make_traverse_pair(n_frames=1788, n_features=2048, random_state=0)
    query, reference = pair.query, pair.reference
    name = "synthetic pair"
n_frames = len(query)
truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
print(name, "-", query.shape[0], "query frames,", reference.shape[0], "reference frames")

# %%
# Calibrate on the first half
# ---------------------------
# The selector must be calibrated on the sequences it will see online: trailing ones. A sweep
# with ``alignment="trailing"`` and ``per_query=True`` gives each query's match quality and
# confidence at every length; :class:`~skvprseq.QueryAdaptiveLength` picks the threshold of
# summed evidence (the confidence times the frames the sequence holds, ``evidence="sum"``;
# ``sweep.frames`` says how many, fewer than the length at the traverse's start) that stops a
# sequence from growing, here for windows that should reach a Recall@1 of 0.9. Chunks of 75
# frames, the paper's window, side by side (step 75) so that each query has one window.
chunks = sv.make_chunks(n_frames, size=75, step=75)
sweep = sv.sequence_sweep(
    query, reference, truth, chunks, alignment="trailing", per_query=True, progress=False
)
half = len(chunks) // 2
adaptive = sv.QueryAdaptiveLength(target_recall=0.9, evidence="sum").fit(
    sweep.confidence[:half], sweep.correct[:half], frames=sweep.frames[:half]
)
print(f"threshold {adaptive.threshold_:.4f} (cosine similarity x frames)")

# %%
# Stream the traverse
# -------------------
# The prior: a window of 75 reference frames around each query's index-aligned frame
# (:func:`~skvprseq.aligned_windows`; from GPS, :func:`~skvprseq.windows_from_positions`).
# Each frame goes through :meth:`~skvprseq.OnlineLocalizer.step`, as on the robot.
windows = sv.aligned_windows(n_frames, size=75)
localizer = sv.OnlineLocalizer(reference, selector=adaptive)
matches, latency = [], []
for t in range(n_frames):
    began = time.perf_counter()
    matches.append(localizer.step(query[t], windows[t]))
    latency.append(time.perf_counter() - began)
match = np.array([m.reference for m in matches])
length = np.array([m.length for m in matches])
correct = np.asarray(truth[np.arange(n_frames), match]).ravel()
second = slice(half * 75, n_frames)  # the part the threshold never saw
print(f"Recall@1 {correct.mean():.3f} (second half {correct[second].mean():.3f})")
print(f"median length {np.median(length):g}, mean {length.mean():.1f}")
print(f"median step {1e3 * np.median(latency):.3f} ms")

# %%
# The same frames through the fixed length nearest the adaptive one's mean cost, for
# comparison: the adaptive length spends long sequences where single frames are ambiguous,
# and short ones elsewhere. (On the synthetic stand-in the comparison may come out either
# way; it depends on the route.)
fixed_length = int(sv.snap_to_grid([length.mean()], np.arange(1, 22, 2))[0])
fixed = sv.OnlineLocalizer(reference, length=fixed_length).localize(query, windows)
fixed_correct = np.asarray(truth[np.arange(n_frames), fixed.reference]).ravel()
print(f"fixed length {fixed_length}: Recall@1 {fixed_correct.mean():.3f}")

# %%
# Matches along the route
# -----------------------
# Each dot is a frame's match, coloured by the length it used; red rings mark wrong matches.
# At the scale of the route (top) the matches follow the true place; the offset of the match
# from the query's own frame (bottom) shows them inside the prior window (grey), where wrong
# matches scatter away from 0.
frames = np.arange(n_frames)
wrong = ~correct
fig, (top, bottom) = plt.subplots(
    2, 1, figsize=(8, 7), sharex=True, layout="constrained", height_ratios=(3, 2)
)
top.plot(frames, frames, color="0.6", linewidth=0.8, label="true place")
points = top.scatter(frames, match, c=length, s=4, cmap="viridis", vmin=1, vmax=21)
top.scatter(frames[wrong], match[wrong], s=14, facecolors="none", edgecolors="red", linewidths=0.5)
top.set(ylabel="matched reference frame", title=name)
top.legend(loc="upper left")
bottom.fill_between(frames, windows[:, 0] - frames, windows[:, 1] - 1 - frames, color="0.9")
bottom.scatter(frames, match - frames, c=length, s=4, cmap="viridis", vmin=1, vmax=21)
bottom.scatter(
    frames[wrong],
    (match - frames)[wrong],
    s=14,
    facecolors="none",
    edgecolors="red",
    linewidths=0.5,
)
bottom.set(xlabel="query frame", ylabel="match - query frame")
fig.colorbar(points, ax=(top, bottom), label="sequence length used")

# %%
# Where the frames are hard (the summer station at the start, snowed-over stretches), the
# confidence stays low and the sequence grows; elsewhere short sequences suffice.
fig, ax = plt.subplots(figsize=(8, 2.5), layout="constrained")
ax.plot(frames, length, linewidth=0.6)
ax.set(xlabel="query frame", ylabel="length", title="length used along the route")
