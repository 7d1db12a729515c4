"""The paper's protocol on synthetic worlds, and its time at Nordland size.

1. Worlds: ``make_traverse_pair`` at two difficulties and three seeds (6000 x 1024 by default),
   each through ``paper_protocol`` at the pair's recommended target. Prints, per world, the
   Sects % and median length of No Seq, Ours, Fixed (Train Len), Fixed (Match Len), whether
   Ours is above the operating curve (and by how much), the ablation, the gamma used, and
   "Adaptive (query)" (Sects %, median and mean length, and its margins above the operating
   curve at its median and at its mean length).
2. "Adaptive (query)" on the real Nordland half (when ``../shared`` has it) and the same
   worlds at targets 0.6, 0.7 and 0.8, as the protocol fits and scores it (threshold chosen
   on the calibration chunks, scored on the test chunks), under both evidence rules of
   ``QueryAdaptiveLength``: Sects %, median and mean length, and the margins above the test
   part's operating curve at its median and at its mean length. No network is fitted here.
3. Coverage: the same worlds through ``paper_protocol(..., coverage=0.8)``: each calibrated
   method's Sects % on the calibration and on the test chunks, and the ceilings (the best
   fixed length's Sects % on each part).
4. Time: the whole protocol (generation excluded: sweep, tuning, fits, report) on an
   11923 x 4096 pair.

Run: ``python benchmarks/bench_protocol.py`` (``--quick`` for 3000-frame worlds and no
Nordland run; ``--n-jobs -1`` for parallel fits; ``--parts adaptive`` for part 2 alone).
"""

import argparse
import time
import warnings

import numpy as np
from _pairs import nordland_pair

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair


def timed_protocol(pair, n_jobs, **options):
    """``paper_protocol`` at the pair's recommended target: ``(report, seconds)``."""
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        report = sv.paper_protocol(
            pair.query,
            pair.reference,
            pair.ground_truth,
            target_recall=pair.recommended_target_recall,
            n_jobs=n_jobs,
            progress=False,
            **options,
        )
    return report, time.perf_counter() - start


def cells(row):
    return f"{row.sects:5.1f} {row.median_length:>4g}"


def worlds(n_frames, n_features, seeds, n_jobs):
    print(f"Synthetic worlds: {n_frames} x {n_features}, chunks of 75 (step 5), lengths 1..21")
    header = (
        f"{'world':<14}{'target':>6}  {'No Seq':>10}  {'Ours':>10}  {'Train Len':>10}  "
        f"{'Match Len':>10}  {'above?':>13}  {'no sel.':>10}  {'gamma':>5}  "
        f"{'Adaptive (query), mean len':>27}  {'vs curve':>8}  {'at mean':>7}  {'time':>5}"
    )
    print(header)
    print("-" * len(header))
    beats = above = adaptive_above = total = 0
    for difficulty in ("medium", "hard"):
        for seed in seeds:
            pair = make_traverse_pair(
                n_frames=n_frames, n_features=n_features, difficulty=difficulty, random_state=seed
            )
            report, elapsed = timed_protocol(pair, n_jobs)
            target = pair.recommended_target_recall
            ours = report.row("Ours")
            adaptive = report.row("Adaptive (query)")
            train_len = report.row("Fixed (Train Len)")
            margin = ours.sects - report.curve_at_ours
            gamma = report.tuning["best_params"]["estimator__regress__gamma"]
            print(
                f"{difficulty + ' s' + str(seed):<14}{target:>6g}  "
                f"{cells(report.row('No Seq'))}  {cells(ours)}  {cells(train_len)}  "
                f"{cells(report.row('Fixed (Match Len)'))}  "
                f"{'yes' if report.above_curve else 'no':>4} {margin:+7.1f}pt  "
                f"{cells(report.row('Ours (no feat. sel.)'))}  {gamma:5g}  "
                f"{cells(adaptive)} {adaptive.mean_length:16.1f}  {adaptive.margin:+8.1f}  "
                f"{adaptive.mean_margin:+7.1f}  {elapsed:4.0f}s"
            )
            total += 1
            beats += ours.sects > train_len.sects
            above += report.above_curve
            adaptive_above += adaptive.margin >= 5
    print(
        f"\nOurs beats Fixed (Train Len) on Sects % in {beats} of {total} worlds; "
        f"above the operating curve in {above} of {total}. Adaptive (query) lies at least 5 "
        f"points above the operating curve at its median length in {adaptive_above} of {total}."
    )


CALIBRATED = ("Fixed (calibrated)", "Ours (calibrated)", "Adaptive (calibrated)")


def coverage(n_frames, n_features, seeds, n_jobs, asked=0.8):
    print(
        f"\nCoverage {asked:g} on the same worlds (no ablation): per calibrated method, Sects % "
        "on the calibration chunks / on the test chunks and the median length; the ceiling is "
        "the best fixed length's Sects % on each part"
    )
    header = f"{'world':<14}{'ceiling':>13}" + "".join(f"{name:>24}" for name in CALIBRATED)
    print(header)
    print("-" * len(header))
    kept = total = 0
    for difficulty in ("medium", "hard"):
        for seed in seeds:
            pair = make_traverse_pair(
                n_frames=n_frames, n_features=n_features, difficulty=difficulty, random_state=seed
            )
            report, _ = timed_protocol(pair, n_jobs, coverage=asked, ablation=False)
            route = report.sweep.recall
            n_calibration = sum(report.split_sizes[part] for part in ("train", "valid"))
            target = report.target_recall
            ceilings = [
                100 * (part >= target).mean(axis=0).max()
                for part in (route[:n_calibration], route[n_calibration:])
            ]
            cells = []
            for name in CALIBRATED:
                found = report.coverage["methods"][name]
                cells.append(
                    f"{found['calibration']:5.1f} / {found['test']:5.1f} "
                    f"{report.row(name).median_length:>4g}"
                )
                total += 1
                kept += found["test"] >= 75 or ceilings[1] < 75
            print(
                f"{difficulty + ' s' + str(seed):<14}{ceilings[0]:6.1f}/{ceilings[1]:5.1f}"
                + "".join(f"{cell:>24}" for cell in cells)
            )
    print(
        f"\nAt least 75 % on the test chunks (or no fixed length can): {kept} of {total} "
        "calibrated methods."
    )


def adaptive_rows(name, sweep, targets):
    """Print "Adaptive (query)" under both evidence rules at each target; return the margins."""
    train, valid, test = sv.paper_split(len(sweep.recall))
    calibration = np.concatenate([train, valid])
    correct, confidence = sweep.correct, sweep.confidence
    margins = {"mean": [], "sum": []}
    for target in targets:
        score = {"lengths": sweep.lengths, "target_recall": target}
        curve = [
            sv.sects_score(correct[test], np.full(len(test), length), **score)
            for length in sweep.lengths
        ]
        cells = []
        for evidence in ("mean", "sum"):
            adaptive = sv.QueryAdaptiveLength(**score, evidence=evidence)
            adaptive.fit(
                confidence[calibration], correct[calibration], frames=sweep.frames[calibration]
            )
            lengths = adaptive.predict(confidence[test], frames=sweep.frames[test])
            sects = sv.sects_score(correct[test], lengths, **score)
            margin = sv.operating_margin_score(correct[test], lengths, **score)
            at_mean = sects - np.interp(lengths.mean(), sweep.lengths, curve)
            margins[evidence].append((margin, at_mean))
            cells.append(
                f"{sects:7.1f} {np.median(lengths):3g} {lengths.mean():5.1f} {margin:+6.1f} "
                f"{at_mean:+6.1f}"
            )
        print(f"{name:<11}{target:>6}   {cells[0]}   {cells[1]}", flush=True)
    return margins


def adaptive_at_targets(n_frames, n_features, seeds, targets=(0.6, 0.7, 0.8)):
    print(
        f"\nAdaptive (query) at targets {', '.join(map(str, targets))}: threshold on the "
        "calibration chunks, scored on the test chunks; the confidence (mean) or the "
        "confidence times the length (sum, the protocol's rule) against the threshold"
    )
    cell = f"{'Sects %':>7} {'Len':>3} {'mean':>5} {'vs cur':>6} {'@mean':>6}"
    header = f"{'data set':<11}{'target':>6}   {'mean: ' + cell}   {'sum: ' + cell}"
    print(header)
    print("-" * len(header))
    data_sets = []
    pair = nordland_pair()
    if pair is not None:
        ground_truth = sv.ground_truth_from_tolerance(len(pair[0]), tolerance=2)
        data_sets.append(("nordland", *pair, ground_truth))
    else:
        print("(no Nordland data: synthetic worlds only)")
    for difficulty in ("medium", "hard"):
        for seed in seeds:
            world = make_traverse_pair(
                n_frames=n_frames, n_features=n_features, difficulty=difficulty, random_state=seed
            )
            name = f"{difficulty} s{seed}"
            data_sets.append((name, world.query, world.reference, world.ground_truth))
    totals = {"mean": [], "sum": []}
    for name, query, reference, ground_truth in data_sets:
        chunks = sv.make_chunks(len(query), size=75, step=5, n_reference=len(reference))
        sweep = sv.sequence_sweep(
            query, reference, ground_truth, chunks, per_query=True, progress=False
        )
        for evidence, margins in adaptive_rows(name, sweep, targets).items():
            totals[evidence] += margins
    for evidence, margins in totals.items():
        at_median, at_mean = np.array(margins).T
        print(
            f"{evidence}: at least 5 points above the operating curve at the median length in "
            f"{(at_median >= 5).sum()} of {len(margins)} cases (smallest {at_median.min():+.1f}); "
            f"above it at the mean length in {(at_mean > 0).sum()} (smallest {at_mean.min():+.1f})"
        )


def nordland(n_jobs):
    pair = make_traverse_pair(n_frames=11923, n_features=4096, difficulty="medium", random_state=0)
    report, elapsed = timed_protocol(pair, n_jobs)
    print(f"\nNordland size (11923 x 4096): whole protocol in {elapsed:.1f} s")
    print(report)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3000-frame worlds, no Nordland")
    parser.add_argument("--n-jobs", type=int, default=None, help="parallel fits (and sweep blocks)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parts = ("worlds", "adaptive", "coverage", "nordland")
    parser.add_argument("--parts", nargs="+", choices=parts, default=parts, help="what to run")
    args = parser.parse_args()
    n_frames = 3000 if args.quick else 6000
    if "worlds" in args.parts:
        worlds(n_frames, 1024, args.seeds, args.n_jobs)
    if "adaptive" in args.parts:
        adaptive_at_targets(n_frames, 1024, args.seeds)
    if "coverage" in args.parts:
        coverage(n_frames, 1024, args.seeds, args.n_jobs)
    if "nordland" in args.parts and not args.quick:
        nordland(args.n_jobs)


if __name__ == "__main__":
    main()
