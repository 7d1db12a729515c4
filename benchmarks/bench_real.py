"""The protocol's report rows on real data: the Nordland half (winter query, summer reference).

For targets 0.6, 0.7 and 0.8 and random_state 0, 1, 2, runs ``paper_protocol`` (chunks of 75
frames, step 5, tolerance 2, the default ``PatchNormalizedThumbnail``, per-query outcomes,
``coverage=0.8``) and prints, per target, each row's Sects %, median length (Len), mean
length and margin above the fixed-length operating curve at its median, over the seeds
(min..max where they differ), the spread of Ours' Sects % over the seeds, and whether each
calibrated method kept the coverage promise on the test part. Every number of the README's
real-data table comes from this script.

``--parts held-out`` checks the coverage promise on held-out stretches instead: on the
Nordland half and on three routes made from it (speed 0.6..1.6, the reference at twice the
frame rate, the query started 300 frames in; windows from noisy positions),
calibrated on the first half of the route and tested on the second, at each target (seed
0): per calibrated method, the test Sects % with the rule before (calibration Sects % >=
100 c) and the candidates after it, the package's rule among them (lower bound at
``--confidence`` and worst stretch >= 100 c), its criterion and the forward check, and the
per-query probability rule (``bench_protocol.py`` has the columns).

Run: ``python benchmarks/bench_real.py`` (``--seeds 0`` for one seed; ``--data DIR`` for
another copy of the Nordland folders, with ``summer/`` and ``winter/`` image folders).
"""

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
from _pairs import NORDLAND, nordland_pair
from _routes import make_routes
from bench_protocol import held_out_header, held_out_line, held_out_summary, new_tally

import skvprseq as sv

ROWS = (
    "No Seq",
    "Ours",
    "Fixed (Train Len)",
    "Fixed (Match Len)",
    "Fixed (Match Sects)",
    "Adaptive (query)",
    "Fixed (calibrated)",
    "Ours (calibrated)",
    "Adaptive (calibrated)",
)


def span(values, spec):
    """``a`` when every seed gives ``a``, else ``min..max``."""
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return "n/a"
    low, high = min(values), max(values)
    if low == high:
        return format(low, spec)
    return f"{format(low, spec)}..{format(high, spec)}"


def table(reports, target):
    print(f"\nTarget Recall@1 {target:g} (test part: {reports[0].split_sizes['test']} chunks)")
    header = (
        f"{'method':<22}{'Sects %':>13}  {'Len':>7}  {'mean len':>10}  {'vs curve':>13}  "
        f"{'at mean':>13}"
    )
    print(header)
    print("-" * len(header))
    for name in ROWS:
        rows = [r.row(name) for r in reports if name in {x.name for x in r.rows}]
        if not rows:
            continue
        print(
            f"{name:<22}{span([r.sects for r in rows], '.1f'):>13}  "
            f"{span([r.median_length for r in rows], 'g'):>7}  "
            f"{span([r.mean_length for r in rows], '.1f'):>10}  "
            f"{span([r.margin for r in rows], '+.1f'):>13}  "
            f"{span([r.mean_margin for r in rows], '+.1f'):>13}"
        )
    ours = [r.row("Ours").sects for r in reports]
    print(
        f"Ours' Sects % over the seeds: {', '.join(f'{s:.1f}' for s in ours)}; spread "
        f"{max(ours) - min(ours):.1f} points"
    )
    coverage = reports[0].coverage
    if coverage is not None:
        for name, values in coverage["methods"].items():
            print(
                f"{name}: calibration {values['calibration']:.1f} %, test "
                f"{values['test']:.1f} % (asked {100 * coverage['asked']:g} %)"
            )
    for note in dict.fromkeys(note for r in reports for note in r.notes):
        print(f"note: {note}")


# The routes of _routes.py checked on held-out stretches, with their labels.
HELD_OUT_ROUTES = {
    "speed 0.6..1.6": "speed 0.6..1.6",
    "reference at twice the frame rate": "ref. 2x rate",
    "started 300 frames in": "started 300 in",
}


def held_out(query, reference, targets, asked, confidence_level, n_jobs):
    print(
        f"\nCoverage {asked:g} at confidence {confidence_level:g} on held-out stretches "
        "(calibrated on the first half, tested on the second): per calibrated method, the "
        "test Sects % @ median length of each rule (point: calibration Sects % >= 100 c, the "
        "rule before; boots: the bootstrap bound; binom: Clopper-Pearson on the independent "
        "windows; worst: every one of 4 calibration stretches >= 100 c; packa: the bound and "
        "the worst stretch, the package's rule), the calibration criterion (b&w: the smaller "
        "of bound and worst stretch) and the forward steps kept (*: "
        "the report says beforehand that c is not promised); last, the per-query probability "
        "rule"
    )
    routes = [("Nordland half", query, reference, sv.ground_truth_from_tolerance(len(query)), {})]
    for route in make_routes(query, reference):
        if route.name in HELD_OUT_ROUTES:
            options = {
                "windows": "positions",
                "query_xy": route.query_xy,
                "reference_xy": route.reference_xy,
                "ref_scale": route.ref_scale,
            }
            label = HELD_OUT_ROUTES[route.name]
            routes.append((label, route.query, route.reference, route.ground_truth, options))
    held_out_header()
    tally = new_tally()
    for label, route_query, route_reference, truth, options in routes:
        for target in targets:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                report = sv.paper_protocol(
                    route_query,
                    route_reference,
                    truth,
                    target_recall=target,
                    coverage=asked,
                    confidence_level=confidence_level,
                    ablation=False,
                    n_jobs=n_jobs,
                    progress=False,
                    **options,
                )
            windows = report.sweep.chunks.reference_windows(route_reference)
            test_windows = windows[-len(report.test_recall) :]
            held_out_line(label, report, test_windows, tally)
    held_out_summary(tally)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=NORDLAND, help="the Nordland folder")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--targets", type=float, nargs="+", default=[0.6, 0.7, 0.8])
    parser.add_argument("--coverage", type=float, default=0.8)
    parser.add_argument("--confidence", type=float, default=0.9)
    parser.add_argument("--n-jobs", type=int, default=None)
    parts = ("table", "held-out")
    parser.add_argument("--parts", nargs="+", choices=parts, default=["table"])
    args = parser.parse_args()
    pair = nordland_pair(args.data)
    if pair is None:
        raise SystemExit(f"no Nordland data at {args.data}: pass --data")
    query, reference = pair
    ground_truth = sv.ground_truth_from_tolerance(len(query), tolerance=2)
    print(
        f"Nordland half: {len(query)} winter queries, {len(reference)} summer references, "
        f"{query.shape[1]} features (PatchNormalizedThumbnail), chunks of 75, step 5"
    )
    if "held-out" in args.parts:
        held_out(query, reference, args.targets, args.coverage, args.confidence, args.n_jobs)
    if "table" not in args.parts:
        return
    for target in args.targets:
        reports, elapsed = [], []
        for seed in args.seeds:
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                reports.append(
                    sv.paper_protocol(
                        query,
                        reference,
                        ground_truth,
                        target_recall=target,
                        coverage=args.coverage,
                        random_state=seed,
                        n_jobs=args.n_jobs,
                        progress=False,
                    )
                )
            elapsed.append(time.perf_counter() - start)
        table(reports, target)
        print(f"protocol time per seed: {', '.join(f'{t:.1f} s' for t in elapsed)}")


if __name__ == "__main__":
    main()
