"""
Real images end to end: the corridor traverses
==============================================

Two walks down the same indoor corridor, 111 frames each (M. Milford, "Vision-based place
recognition: how low can you go?", IJRR 2013, via VPR-Bench): images in, sweep, required
lengths and the protocol's report out. The images are described by
:class:`~skvprseq.PatchNormalizedThumbnail`, the SeqSLAM descriptor: a small grayscale
thumbnail, normalized patch by patch. It needs no trained weights and keeps the spatial
layout (feature ``j`` is always the same pixel of the view), which the appearance variation
of the method relies on.

The same run from the command line::

    skvprseq evaluate --query-images corridor/query --reference-images corridor/ref \\
        --ground-truth corridor/ground_truth_pairs.npy --target-recall 0.6 \\
        --out corridor-report
"""

# %%
# Load the images and the ground truth
# ------------------------------------
# The data live in the project's shared folder, next to the repository. Sphinx-gallery runs
# this script from ``examples/``; run by hand, it may also be started from the repository
# root, so both places are tried.
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import skvprseq as sv
from skvprseq.datasets import load_ground_truth, load_image_folder, make_traverse_pair
from skvprseq.plotting import OperatingCurveDisplay, RecallSweepDisplay, RequiredLengthDisplay

candidates = [Path.cwd().parent, Path.cwd()]
corridor = next(
    (
        root / ".." / "shared" / "data" / "corridor"
        for root in candidates
        if (root / ".." / "shared" / "data" / "corridor" / "query").is_dir()
    ),
    None,
)
if corridor is not None:
    query_images = load_image_folder(corridor / "query")
    reference_images = load_image_folder(corridor / "ref")
    ground_truth = load_ground_truth(
        corridor / "ground_truth_pairs.npy", len(query_images), len(reference_images)
    )
else:
    # Without the data, synthetic 32 x 64 "images" stand in, so that the code below runs.
    print("The corridor data were not found next to the repository; using synthetic images.")
    stand_in = make_traverse_pair(n_frames=111, n_features=32 * 64, random_state=0)
    to_images = lambda x: (255 * x / x.max()).astype(np.uint8).reshape(-1, 32, 64)  # noqa: E731
    query_images, reference_images = to_images(stand_in.query), to_images(stand_in.reference)
    ground_truth = stand_in.ground_truth
print("query images:", query_images.shape, query_images.dtype)
print("reference images:", reference_images.shape)
print("correct references per query:", np.unique(ground_truth.sum(axis=1)))

# %%
# Two query frames and the reference frames that match them. The walks differ in lighting
# and in where the camera points; the corridor repeats itself (doors, lights), which is
# what makes single frames ambiguous.
fig, axes = plt.subplots(2, 2, figsize=(7, 5), layout="constrained")
for column, frame in enumerate((20, 80)):
    axes[0, column].imshow(query_images[frame], cmap="gray")
    axes[0, column].set_title(f"query {frame}")
    axes[1, column].imshow(reference_images[frame], cmap="gray")
    axes[1, column].set_title(f"reference {frame}")
for ax in axes.flat:
    ax.set_axis_off()

# %%
# Descriptors and the sweep
# -------------------------
# 32 x 64 thumbnails with 4 x 4 normalization patches give 2048 features per frame. With
# 111 frames the windows must be small: 25 frames every 2 frames, 44 chunks.
describe = sv.PatchNormalizedThumbnail(thumbnail_shape=(32, 64), patch_size=4)
query = describe.fit_transform(query_images)
reference = describe.fit_transform(reference_images)
chunks = sv.make_chunks(len(query), size=25, step=2, n_reference=len(reference))
sweep = sv.sequence_sweep(query, reference, ground_truth, chunks, progress=False)
print(chunks)
print("mean Recall@1 per length:", sweep.mean_recall().round(2))

# %%
# Sequences help a lot here: the mean recall climbs from the single-frame value to near 1.
# At the target 0.6 most windows need only a few frames, some need long sequences.
target = 0.6
RecallSweepDisplay.from_sweep(sweep, target_recall=target)

# %%
RequiredLengthDisplay.from_sweep(sweep, target_recall=target)

# %%
# Other descriptors: a precomputed similarity
# -------------------------------------------
# VPR-Bench ships similarity matrices of ten VPR techniques for this pair. The sweep takes
# any ``(n_query, n_reference)`` similarity (higher is better) instead of descriptors; here
# HybridNet, the descriptor of the paper, against the thumbnails.
if corridor is not None:
    similarity = np.load(corridor / "similarity" / "HybridNet.npy")
    hybridnet = sv.sequence_sweep(None, None, ground_truth, chunks, similarity=similarity)
    print("length      thumbnails  HybridNet")
    for length, ours, theirs in zip(sweep.lengths, sweep.mean_recall(), hybridnet.mean_recall()):
        print(f"{length:6d}  {ours:14.2f}  {theirs:9.2f}")

# %%
# The protocol on 44 chunks
# -------------------------
# The protocol runs as on any pair, but 13 training, 9 validation and 22 test chunks are
# far too few to tune anything (the report says so in its notes) or to show the learned
# model's benefit: treat the numbers as a demonstration that real images go through the
# whole pipeline, not as a result.
report = sv.protocol_from_sweep(
    sweep,
    chunks.reference_windows(reference),
    target_recall=target,
    progress=False,
    name="corridor, patch-normalized thumbnails",
)
print(report)

# %%
# Most calibration chunks (the first half of the walk) reach the target with a single
# frame, while the second half holds the hard stretch; what the model learned from 13
# training chunks shows in its predictions next to the lengths the test chunks needed:
print("predicted:", report.predicted_lengths)
print("required: ", report.required_lengths)

# %%
# On the operating curve, a few frames more than one would already meet the target in every
# test chunk: on a route this short, a fixed length chosen from the sweep is the sensible
# choice, and the learned model needs a longer calibration route.
OperatingCurveDisplay.from_report(report)
