"""The paper's protocol on synthetic worlds, and its time at Nordland size.

1. Worlds: ``make_traverse_pair`` at two difficulties and three seeds (6000 x 1024 by default),
   each through ``paper_protocol`` at the pair's recommended target. Prints, per world, the
   Sects % and median length of No Seq, Ours, Fixed (Train Len), Fixed (Match Len), whether
   Ours is above the operating curve (and by how much), the ablation, the gamma used, and
   "Adaptive (query)" (Sects %, median and mean length, and its margins above the operating
   curve at its median and at its mean length).
2. Time: the whole protocol (generation excluded: sweep, tuning, fits, report) on an
   11923 x 4096 pair.

Run: ``python benchmarks/bench_protocol.py`` (``--quick`` for 3000-frame worlds and no
Nordland run; ``--n-jobs 2`` to parallelize the tuning).
"""

import argparse
import time
import warnings

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair


def timed_protocol(pair, n_jobs):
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


def nordland(n_jobs):
    pair = make_traverse_pair(n_frames=11923, n_features=4096, difficulty="medium", random_state=0)
    report, elapsed = timed_protocol(pair, n_jobs)
    print(f"\nNordland size (11923 x 4096): whole protocol in {elapsed:.1f} s")
    print(report)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3000-frame worlds, no Nordland")
    parser.add_argument("--n-jobs", type=int, default=None, help="parallel fits in tuning")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    n_frames = 3000 if args.quick else 6000
    worlds(n_frames, 1024, args.seeds, args.n_jobs)
    if not args.quick:
        nordland(args.n_jobs)


if __name__ == "__main__":
    main()
