"""
A robot without GPS: its own track as the prior
===============================================

The position prior of :ref:`online` comes from index-aligned traverses or from GPS. A robot
that drives the route at its own, varying speed has neither: query frame ``i`` is not near
reference frame ``i``, and it may have no GPS at all. It still has its own estimate.
``OnlineLocalizer(..., prior="track")`` searches the whole reference until its matches agree
on a track, then searches a window centered where the track predicts the robot is now, and
searches everywhere again when it is lost (the rule: :ref:`def-tracking-prior`).

This example drives the Nordland railway at a speed swinging between 0.6 and 1.6 reference
frames a query frame, compares the track with windows centered on the truth (what a
calibration with ground-truth windows sees) and with a global search, then calibrates the
query-adaptive length inside the windows the track will search
(``paper_protocol(windows="tracked")``) and deploys it.
"""

# %%
# A route driven at a varying speed
# ---------------------------------
# The Nordland half (winter against summer), with the winter train driving at its own speed:
# query frame ``i`` is winter frame ``round(t_i)``, ``t`` advancing by a speed that swings
# between 0.6 and 1.6 reference frames a frame. Winter frame ``k`` shows summer frame ``k``'s
# place, so the ground truth is known: the summer frames within 2 of ``round(t_i)``. Without
# the data (next to the repository), a synthetic pair stands in.
from pathlib import Path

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
    reference = describe.fit_transform(load_image_folder(nordland / "summer"))
else:
    print("The Nordland data were not found next to the repository; using a synthetic pair.")
    pair = make_traverse_pair(n_frames=1788, n_features=256, random_state=0)
    winter, reference = pair.query, pair.reference
n_reference = len(reference)
speed = 1.1 + 0.5 * np.sin(2 * np.pi * np.arange(n_reference) / 300)
place = np.r_[0.0, np.cumsum(speed)]
frames = np.round(place[place <= n_reference - 1]).astype(np.int64)
query = winter[frames]
rows = np.repeat(np.arange(len(frames)), 5)
columns = (frames[:, None] + np.arange(-2, 3)).ravel()
inside = (columns >= 0) & (columns < n_reference)
truth = sv.as_ground_truth(np.c_[rows[inside], columns[inside]], len(frames), n_reference)
print(f"{len(query)} query frames over {n_reference} reference frames")

# %%
# Three priors, one length
# ------------------------
# Trailing sequences of 11 frames that search five velocities. Windows of 75 around the
# truth are what no robot has; the track and the global search are what it has.
velocities = (0.6, 0.8, 1.0, 1.25, 1.6)
centre = np.clip(frames - 37, 0, n_reference - 75)
around_truth = np.c_[centre, centre + 75]


def recall(result):
    return float(np.mean(truth[np.arange(len(query)), result.reference]))


options = {"length": 11, "velocities": velocities}
windowed = sv.OnlineLocalizer(reference, **options).localize(query, around_truth)
tracked = sv.OnlineLocalizer(reference, prior="track", **options).localize(query)
searching = sv.OnlineLocalizer(reference, prior="global", **options).localize(query)
print(f"windows of 75 around the truth  Recall@1 {recall(windowed):.3f}")
print(
    f"prior='track'                     Recall@1 {recall(tracked):.3f} "
    f"({tracked.tracked.mean():.0%} of frames tracked, from frame "
    f"{int(np.argmax(tracked.tracked))})"
)
print(f"prior='global'                    Recall@1 {recall(searching):.3f}")

# %%
# Calibrate inside the track's windows
# ------------------------------------
# ``windows="tracked"`` runs the track over the query traverse, causally, and places each
# chunk's window where the track's windows were: the length rules are calibrated in the
# windows the robot will search.
report = sv.paper_protocol(
    query,
    reference,
    truth,
    target_recall=0.7,
    windows="tracked",
    lengths=[1, 3, 5, 7, 9, 11],
    velocities=velocities,
    enhance=None,
    alignment="trailing",
    param_grid=None,
    ablation=False,
    progress=False,
    random_state=0,
)
print(report)

# %%
# Deploy: the robot switched on at the test part
# ----------------------------------------------
# Each rule fitted on the calibration part, with the track as its prior, on the test part's
# frames: the localizer knows nothing when it starts there. While it searches the whole
# reference, a rule's length gives way to the grid's longest (a search of the whole route
# needs the strongest evidence); inside its windows, the rule decides.
first = int(report.query_start.min())
for method in ("Fixed (Train Len)", "Ours", "Adaptive (query)"):
    robot = sv.OnlineLocalizer(
        reference,
        selector=report.models[method],
        lengths=report.lengths,
        velocities=velocities,
        prior="track",
    )
    deployed = robot.localize(query[first:])
    correct = truth[np.arange(first, len(query)), deployed.reference]
    print(
        f"{method:<18} test part (query frames {first}:{len(query)}): Recall@1 "
        f"{np.mean(correct):.3f}, mean length {deployed.length.mean():.1f}, "
        f"{deployed.tracked.mean():.0%} of frames tracked"
    )
