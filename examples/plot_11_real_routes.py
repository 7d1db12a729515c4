"""
Real routes: a traverse driven at a changing speed, a GPS prior, contrast enhancement
=====================================================================================

Two drives along a route are rarely recorded frame for frame: the vehicles move at different
and changing speeds, and the coarse position prior comes from a GPS, not from the frame
index. This example drives the winter traverse of the Nordland half at a speed swinging
smoothly between 0.6 and 1.6 summer frames per frame, gives it a noisy GPS, and shows what
each part of the matching does to Recall@1 at each sequence length:

- **straight sequences in windows from the frame rates** (what a frame-aligned method does):
  the windows drift off the route and longer sequences take the wrong reference frames;
- **windows from the GPS prior** (:func:`~skvprseq.chunks_from_positions`): the windows hold
  the route again;
- **a velocity search** (SeqSLAM's trajectories, ``velocities=``): each candidate is scored at
  its best speed, and longer sequences help again;
- **local contrast enhancement** (``enhance=``), SeqSLAM's normalization of each query's row.

The user guide's :ref:`real-routes` page has the measurements of these choices on more routes
(``benchmarks/bench_real_routes.py``).
"""

# %%
# A route driven at a changing speed
# ----------------------------------
# Frame k of winter and of summer show the same place, so a query made of winter frames at
# chosen places has its ground truth by construction. Without the Nordland data (next to the
# repository), a synthetic pair stands in, and the numbers are then not Nordland's.
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import skvprseq as sv
from skvprseq.datasets import load_image_folder, make_traverse_pair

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
    winter = describe.fit_transform(load_image_folder(nordland / "winter"))
    summer = describe.fit_transform(load_image_folder(nordland / "summer"))
    name = "Nordland half"
else:
    print("The Nordland data were not found next to the repository; using a synthetic pair.")
    pair = make_traverse_pair(n_frames=1788, n_features=512, random_state=0)
    winter, summer = pair.query, pair.reference
    name = "synthetic stand-in"

# The speed: 1.1 +- 0.5 summer frames per winter frame, a period of 300 frames.
speed = 1.1 + 0.5 * np.sin(2 * np.pi * np.arange(3000) / 300)
place = np.concatenate([[0.0], np.cumsum(speed)])
place = place[place <= len(summer) - 1]
query = winter[np.round(place).astype(int)]
pairs = [(i, j) for i, p in enumerate(place) for j in range(round(p) - 2, round(p) + 3)]
pairs = np.array([(i, j) for i, j in pairs if 0 <= j < len(summer)])
ground_truth = sv.as_ground_truth(pairs, len(query), len(summer))
# A GPS with 3 frames of noise along the route; the reference's positions are its frames.
rng = np.random.default_rng(0)
query_xy = np.c_[place + rng.normal(scale=3.0, size=len(place)), np.zeros(len(place))]
reference_xy = np.c_[np.arange(len(summer), dtype=float), np.zeros(len(summer))]
print(f"{name}: {len(query)} query frames at 0.6 to 1.6 summer frames per frame")

# %%
# Four ways to match
# ------------------
# The chunks hold 75 query frames (82 summer frames at the mean speed of 1.1), every 5.
lengths = np.arange(1, 22, 2)
scale = float(np.mean(np.diff(place)))
linear = sv.make_chunks(len(query), size=75, step=5, n_reference=len(summer), ref_scale=scale)
gps = sv.chunks_from_positions(
    query_xy, reference_xy, size=75, step=5, reference_size=linear.reference_size, ref_scale=scale
)
variants = {
    "windows from the frame rates": (linear, {}),
    "windows from the GPS": (gps, {}),
    "GPS + velocity search": (gps, {"velocities": (0.6, 0.8, 1.0, 1.25, 1.6)}),
    "GPS + velocities + contrast": (gps, {"velocities": (0.6, 0.8, 1.0, 1.25, 1.6), "enhance": 10}),
}
recall = {}
for label, (chunks, options) in variants.items():
    sweep = sv.sequence_sweep(
        query, summer, ground_truth, chunks, lengths=lengths, progress=False, **options
    )
    recall[label] = sweep.mean_recall()
    print(f"{label:<30} Recall@1 at L=1: {recall[label][0]:.2f}, at L=21: {recall[label][-1]:.2f}")

# %%
# Recall@1 against sequence length
# --------------------------------
# With windows off the route, no length finds the place; with straight sequences, a longer
# sequence leaves the route's trajectory; with the velocity search, it follows it.
fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
for label, values in recall.items():
    ax.plot(lengths, values, marker="o", label=label)
ax.set(xlabel="sequence length", ylabel="mean Recall@1 of the chunks", ylim=(0, 1), title=name)
ax.legend()
plt.show()

# %%
# Letting the protocol choose
# ---------------------------
# ``paper_protocol`` chooses, on the calibration chunks only, whether to search velocities
# and whether to enhance contrast (``velocities="auto"``, ``enhance="auto"``, the defaults),
# and its report says what each candidate gave:
report = sv.paper_protocol(
    query,
    summer,
    ground_truth,
    target_recall=0.7,
    ref_scale=scale,
    windows="positions",
    query_xy=query_xy,
    reference_xy=reference_xy,
    param_grid=None,
    ablation=False,
    progress=False,
    name=f"{name}, speed 0.6 to 1.6",
)
print(report.to_text().split("Matching: ")[1].split("\n")[0])
