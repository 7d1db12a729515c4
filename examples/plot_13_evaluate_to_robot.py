"""
From evaluation to the robot: evaluate, save, localize
======================================================

``skvprseq evaluate`` calibrates the length rules on the first half of a recorded traverse
pair and reports on the second; with ``--save-models`` it also saves each rule it fitted on
the calibration part (Fixed (Train Len), Ours, Adaptive (query) and, with ``--coverage``, the
calibrated ones) as a localizer in ``models/<method>/``, and ends with the ``skvprseq
localize`` command of the one the report recommends. ``skvprseq localize --model`` then runs
that rule frame by frame, with trailing sequences, as a robot would (see :ref:`online`).

The two commands, as a user types them::

    skvprseq evaluate --query query.npy --reference reference.npy --tolerance 2 \\
        --target-recall 0.8 --alignment trailing --save-models --out calibrated
    skvprseq localize --model calibrated/models/adaptive-query \\
        --query query.npy --reference reference.npy --window 75 --tolerance 2 --out online

Here both run through ``skvprseq.cli.main`` on a synthetic pair, and the online run is
checked against what the protocol predicted for the test part.
"""

# %%
# A recorded traverse pair
# ------------------------
# Two drives of the same route, saved as descriptor files as a user's would be.
import csv
import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from skvprseq.cli import main
from skvprseq.datasets import make_traverse_pair

pair = make_traverse_pair(n_frames=1500, n_features=128, random_state=0)
folder = Path(tempfile.mkdtemp())
np.save(folder / "query.npy", pair.query)
np.save(folder / "reference.npy", pair.reference)
traverses = ["--query", folder / "query.npy", "--reference", folder / "reference.npy"]

# %%
# Calibrate with trailing sequences, and save the rules
# -----------------------------------------------------
# A robot has no frames after the current one: calibrated on centered sequences (the default
# of ``evaluate``, the paper's offline setting), the lengths would be measured with future
# frames, and the saves would say so with a warning. ``--alignment trailing`` calibrates on
# the sequences the robot will match.
calibrated = folder / "calibrated"
main(
    [
        "evaluate",
        *map(str, traverses),
        "--tolerance=2",
        "--target-recall=0.8",
        "--alignment=trailing",
        "--no-tune",
        "--no-ablation",
        "--no-progress",
        "--save-models",
        f"--out={calibrated}",
    ]
)

# %%
# The summary's last line is the command to run. Each folder of ``models/`` is a
# :func:`~skvprseq.save_localizer` save: the rule, the settings it was calibrated under
# (lengths, metric, exclusion, velocities, contrast enhancement, ``ref_scale``) and the
# alignment of its calibration.
report = json.loads((calibrated / "report.json").read_text())
manifest = json.loads((calibrated / "models" / "adaptive-query" / "localizer.json").read_text())
print(sorted(path.name for path in (calibrated / "models").iterdir()))
print(manifest["localizer"], manifest["calibration"])

# %%
# Localize on the robot
# ---------------------
# The same traverses here, so that the online run can be compared with the report; on the
# robot, ``--query`` is the new drive. ``--window 75`` gives each frame the 75 reference
# frames centered on it.
online = folder / "online"
main(
    [
        "localize",
        "--model",
        str(calibrated / "models" / "adaptive-query"),
        *map(str, traverses),
        "--window=75",
        "--tolerance=2",
        "--no-progress",
        f"--out={online}",
    ]
)
with (online / "matches.csv").open(newline="") as file:
    matches = list(csv.DictReader(file))
length = np.array([int(row["length"]) for row in matches])
correct = np.array([int(row["correct"]) for row in matches], dtype=bool)

# %%
# What the protocol predicted, frame by frame
# -------------------------------------------
# The centre query of each test chunk has the chunk's own reference window as its centered
# window: there, the online length is the one the protocol's test part gave that query.
starts = np.array(report["test_chunks"]["query_start"])
centres = starts + 75 // 2
predicted = np.array(report["test_chunks"]["lengths"]["Adaptive (query)"])[:, 75 // 2]
print("online lengths equal the protocol's at", np.mean(length[centres] == predicted) * 100, "%")

fig, ax = plt.subplots(figsize=(8, 3))
ax.plot(length, lw=0.6, color="0.6", label="online length (localize)")
ax.plot(centres, predicted, "o", ms=3, color="C0", label="protocol's test part (evaluate)")
ax.axvline(starts[0], color="k", ls=":", lw=1)
ax.text(starts[0], ax.get_ylim()[1], " test part", va="top")
ax.set_xlabel("query frame")
ax.set_ylabel("sequence length")
ax.set_title(
    f"Adaptive (query) online: Recall@1 {correct[starts[0] :].mean():.3f} on the test part"
)
ax.legend(loc="upper left", fontsize="small")
fig.tight_layout()
