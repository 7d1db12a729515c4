"""Recall@1 of a speed range against five and 21 velocities, on the Nordland half driven at a
varying speed.

The route (``_routes.py``, "speed 0.6..1.6"): query frame ``i`` is winter frame ``round(t_i)``,
``t`` advancing by a speed that swings smoothly between 0.6 and 1.6 reference (summer) frames
per query frame; ground truth within 2 reference frames of ``t_i``. Cosine similarity of
patch-normalized thumbnails, ``ref_scale=1`` (velocities are reference frames per query
frame). Compared, at lengths 11 and 21, for trailing sequences (a robot's) and centered ones:

- the five velocities (0.6, 0.8, 1, 1.25, 1.6), the package's recommended search;
- 21 velocities, 0.6 to 1.6 in steps of 0.05;
- ``speed_range=(0.6, 1.6)``: every velocity ``e / (L - 1)`` of each length (11 at L = 11,
  21 at L = 21).

Two priors: a global search (every reference frame a candidate, query windows of 75 frames)
and windows of 75 reference frames around the truth (``chunks_from_ground_truth``, step 5).
Each line prints the mean Recall@1 at 11 and 21 and the sweep's time.

Run: ``python benchmarks/bench_speed_range.py`` (``--data DIR`` for another copy of the
Nordland folders).
"""

import argparse
import time
import warnings

import numpy as np
from _pairs import NORDLAND, nordland_pair
from _routes import make_routes

import skvprseq as sv

LENGTHS = (1, 5, 11, 21)
SETTINGS = {
    "five velocities": {"velocities": (0.6, 0.8, 1.0, 1.25, 1.6)},
    "21 velocities (step 0.05)": {"velocities": tuple(np.round(np.arange(12, 33) / 20, 2))},
    "speed_range=(0.6, 1.6)": {"speed_range": (0.6, 1.6)},
}


def priors(route):
    """The two windows: a global search, and windows of 75 around the truth."""
    n_query, n_reference = len(route.query), len(route.reference)
    starts = np.arange(0, n_query - 75 + 1, 75)
    global_search = sv.Chunks(starts, np.zeros_like(starts), 75, n_reference, n_query, n_reference)
    around = sv.chunks_from_ground_truth(route.ground_truth, size=75, step=5, reference_size=75)
    return {"global search": global_search, "windows of 75 around the truth": around}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=NORDLAND, help="the folder of summer/ and winter/")
    args = parser.parse_args()
    pair = nordland_pair(args.data)
    if pair is None:
        print(f"no Nordland folders in {args.data}")
        return
    winter, summer = pair
    route = next(r for r in make_routes(winter, summer) if r.name.startswith("speed"))
    print(
        f"{route.name}: {len(route.query)} query frames against {len(route.reference)} "
        f"reference frames; lengths {LENGTHS}"
    )
    column = {length: LENGTHS.index(length) for length in (11, 21)}
    for alignment in ("trailing", "centered"):
        for prior, chunks in priors(route).items():
            print(f"\n{alignment} sequences, {prior} ({len(chunks)} chunks):")
            print(f"  {'setting':<28}{'R@1 at 11':>10}{'at 21':>8}{'time':>9}")
            for label, options in SETTINGS.items():
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)  # the black summer frames
                    sweep = sv.sequence_sweep(
                        route.query,
                        route.reference,
                        route.ground_truth,
                        chunks,
                        lengths=LENGTHS,
                        alignment=alignment,
                        progress=False,
                        **options,
                    )
                seconds = time.perf_counter() - start
                mean = sweep.mean_recall()
                print(
                    f"  {label:<28}{mean[column[11]]:10.3f}{mean[column[21]]:8.3f}{seconds:8.1f}s"
                )


if __name__ == "__main__":
    main()
