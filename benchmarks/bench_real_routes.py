"""Recall@1 against sequence length on real routes that are not frame-aligned, before and
after the real-routes work: velocities, windows where the route is, contrast enhancement.

The routes are made from the Nordland half (``_routes.py``): the winter traverse as the query,
the summer traverse as the reference, with the query

- aligned (the Nordland half as it is, frame k against frame k);
- driven at a speed swinging smoothly between 0.6 and 1.6 reference frames per query frame;
- recorded at half the reference's frame rate (every second frame);
- started 300 frames into the route;
- recorded by a fast camera, 6 to 10 frames per reference frame of distance at a varying
  speed, as it is and thinned to one frame per reference frame of distance by its odometry
  (``resample_by_distance``, as the paper's 1 m sampling).

Chunks of 75 query frames (more where the query has more frames than the reference: at least
75 reference frames per window), step 5, ground truth within 2 reference frames of each query's
place, lengths 1, 3, ..., 21, cosine similarity of patch-normalized thumbnails. For each route,
the variants are

- ``before``: what the package did before (windows from the frame rates, ``make_chunks`` with
  the route's mean ``ref_scale``, and sequences of consecutive reference frames);
- ``slope``: the same windows, sequences following ``ref_scale`` (the rule now);
- ``gps windows``: windows from noisy positions (``chunks_from_positions``, 3 frames of noise);
- ``gps + velocities``: those windows and the velocity search (``VELOCITIES``);
- ``gps + velocities + enhance R``: and local contrast enhancement of radius R;
- ``gt windows + velocities``: windows from the ground truth (``chunks_from_ground_truth``).

Printed: each variant's mean Recall@1 at lengths 1, 5, 11 and 21, the share of queries whose
window holds a correct reference ("in window"), and the time of its sweep; then what the
protocol chooses on each route's calibration half (GPS windows, target 0.7: the mean Sects %
of the fixed lengths of each candidate setting, as ``paper_protocol(velocities="auto",
enhance="auto")`` decides). The README's real-routes table comes from this script.

Run: ``python benchmarks/bench_real_routes.py`` (``--data DIR`` for another copy of the
Nordland folders; ``--velocities``/``--enhance`` to try other settings).
"""

import argparse
import time
import warnings

import numpy as np
from _pairs import NORDLAND, nordland_pair
from _routes import make_routes

import skvprseq as sv
from skvprseq.evaluation._matching import choose

LENGTHS = np.arange(1, 22, 2)
SHOWN = (1, 5, 11, 21)
VELOCITIES = (0.6, 0.8, 1.0, 1.25, 1.6)


def straight(chunks):
    """The same windows with sequences of consecutive reference frames (the rule before)."""
    return sv.Chunks(
        chunks.query_start,
        chunks.reference_start,
        chunks.query_size,
        chunks.reference_size,
        chunks.n_query,
        chunks.n_reference,
        ref_scale=1.0,
    )


def in_window(route, chunks):
    """The share of the chunks' queries whose window holds a correct reference."""
    truth = route.ground_truth
    hits = 0
    for s, r in zip(chunks.query_start, chunks.reference_start):
        block = truth[s : s + chunks.query_size, r : r + chunks.reference_size]
        hits += int((np.asarray(block.sum(axis=1)).ravel() > 0).sum())
    return hits / (len(chunks) * chunks.query_size)


def variants(route, velocities, radii):
    n_query, n_reference = len(route.query), len(route.reference)
    # Windows of 75 query frames, and at least 75 reference frames (a fast camera's chunks
    # hold more query frames).
    size = max(75, round(75 / route.ref_scale))
    reference_size = round(size * route.ref_scale)
    geometry = dict(size=size, step=5, reference_size=reference_size, ref_scale=route.ref_scale)
    try:
        linear = sv.make_chunks(
            n_query, size=size, step=5, n_reference=n_reference, ref_scale=route.ref_scale
        )
    except ValueError:
        linear = None  # the frame-rate windows leave the reference traverse
    gps = sv.chunks_from_positions(route.query_xy, route.reference_xy, **geometry)
    truth = sv.chunks_from_ground_truth(route.ground_truth, **geometry)
    if linear is not None:
        yield "before", straight(linear), {}
        yield "slope", linear, {}
    yield "gps windows", gps, {}
    yield "gps + velocities", gps, {"velocities": velocities}
    for radius in radii:
        yield (
            f"gps + velocities + enhance {radius}",
            gps,
            {
                "velocities": velocities,
                "enhance": radius,
            },
        )
    yield "gt windows + velocities", truth, {"velocities": velocities}


def protocol_choice(route, target_recall=0.7):
    """What paper_protocol chooses on the route's calibration half, with GPS windows."""
    size = max(75, round(75 / route.ref_scale))
    chunks = sv.chunks_from_positions(
        route.query_xy,
        route.reference_xy,
        size=size,
        step=5,
        reference_size=round(size * route.ref_scale),
        ref_scale=route.ref_scale,
    )
    train, valid, _ = sv.paper_split(len(chunks))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        velocities, enhance, summary = choose(
            route.query,
            route.reference,
            route.ground_truth,
            chunks,
            np.concatenate([train, valid]),
            target_recall=target_recall,
            velocities="auto",
            enhance="auto",
            lengths=LENGTHS,
            progress=False,
        )
    tried = ", ".join(
        f"{'v' if len(c['velocities']) > 1 else '1'}{'+e' if c['enhance'] else ''} "
        f"{c['mean_sects']:.1f}"
        for c in summary["candidates"]
    )
    chosen = ("velocities" if len(velocities) > 1 else "straight") + (
        f" + enhance {enhance}" if enhance else ""
    )
    return f"{chosen} ({tried})"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=NORDLAND, help="folder with summer/ and winter/")
    parser.add_argument("--velocities", default=",".join(map(str, VELOCITIES)))
    parser.add_argument("--enhance", default="5,10", help="contrast radii to try")
    parser.add_argument("--routes", default="", help="only the routes whose name has this text")
    args = parser.parse_args()
    pair = nordland_pair(args.data)
    if pair is None:
        raise SystemExit(f"no Nordland data in {args.data}")
    winter, summer = pair
    velocities = tuple(float(v) for v in args.velocities.split(","))
    radii = [int(r) for r in args.enhance.split(",") if r]
    print(f"velocities {velocities}; lengths {LENGTHS.tolist()}; chunks of 75, step 5")
    header = f"{'variant':<34}" + "".join(f"{'L=' + str(L):>8}" for L in SHOWN)
    header += f"{'in window':>11}{'sweep s':>9}"
    for route in make_routes(winter, summer):
        if args.routes not in route.name:
            continue
        print(f"\n{route.name}: {len(route.query)} query, {len(route.reference)} reference frames")
        print(header)
        for name, chunks, options in variants(route, velocities, radii):
            began = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # summer's black frames, named once
                sweep = sv.sequence_sweep(
                    route.query,
                    route.reference,
                    route.ground_truth,
                    chunks,
                    lengths=LENGTHS,
                    progress=False,
                    **options,
                )
            elapsed = time.perf_counter() - began
            recall = sweep.mean_recall()
            cells = "".join(f"{recall[list(LENGTHS).index(L)]:8.3f}" for L in SHOWN)
            print(f"{name:<34}{cells}{in_window(route, chunks):11.3f}{elapsed:9.2f}")
        print(f"protocol's choice at target 0.7: {protocol_choice(route)}")


if __name__ == "__main__":
    main()
