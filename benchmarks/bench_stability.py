"""How much the protocol's Ours row depends on ``random_state``, before and after the remedy.

Per data set, the sweep runs once, then ``protocol_from_sweep`` runs for each
``random_state`` (0, 1, 2) under each variant:

- ``before``: the previous default: one network (``n_networks=1``), ``gamma`` searched among
  0.01, 0.03, 0.1, 0.3 and 1 on 5 blocked folds;
- ``ensemble`` (``--variants``): 3 networks averaged, the same search;
- ``fixed`` (``--variants``): one network, ``gamma=0.3`` (the default grid);
- ``after``: the protocol's defaults: 3 networks averaged, ``gamma=0.3``.

Data sets: the real Nordland pair of ``--nordland`` (winter queries against summer
references, 1788 frames, ``PatchNormalizedThumbnail``, tolerance 2) at targets 0.6, 0.7 and
0.8, and ``make_traverse_pair`` worlds (medium and hard, pair seeds 0-2, 6000 x 1024) at their
recommended targets. Prints, per data set and variant, Ours' Sects % and median length for each
``random_state``, the spread of Sects % (max - min), Ours' margin above the operating curve
(mean over the seeds), the gamma chosen, the noise of the tuning (the standard deviation over
the seeds of each candidate's mean margin on the folds, averaged over the candidates) and the
mean protocol time (sweep excluded, no ablation, ``--n-jobs`` parallel fits); then the whole
default ``paper_protocol`` (sweep, tuning, fits, ablation, report) on an 11923 x 4096 pair with
``n_jobs=-1`` for each variant, and the training time per network of its final fit.

Run: ``python benchmarks/bench_stability.py`` (about 15 minutes on 2 quiet cores); ``--quick``
for 3000-frame worlds and no Nordland-size run (about 5 minutes).
"""

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
from _pairs import NORDLAND, nordland_pair
from bench_protocol import timed_protocol

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair

SEARCH_GRID = {"estimator__regress__gamma": (0.01, 0.03, 0.1, 0.3, 1.0)}
# (networks, grid; None: the protocol's default grid), or None: the protocol's defaults.
VARIANTS = {
    "before": (1, SEARCH_GRID),
    "ensemble": (3, SEARCH_GRID),
    "fixed": (1, None),
    "after": None,
}
GAMMA = "estimator__regress__gamma"


def protocol_options(variant, n_chunks, random_state):
    """``protocol_from_sweep`` keywords of a variant (``after``: the defaults)."""
    if VARIANTS[variant] is None:
        return {"random_state": random_state}
    n_networks, grid = VARIANTS[variant]
    _, valid, test = sv.paper_split(n_chunks)
    # What the protocol's default estimator was before, with the ensemble size of the variant.
    estimator = sv.paper_pipeline(
        regress__validation_fraction=len(valid) / (n_chunks - len(test)),
        regress__n_networks=n_networks,
        regress__random_state=random_state,
    )
    return (
        {"estimator": estimator} if grid is None else {"estimator": estimator, "param_grid": grid}
    )


def nordland_sets(folder):
    pair = nordland_pair(folder)
    if pair is None:
        print(f"(no Nordland data in {folder}: skipped)")
        return []
    query, reference = pair
    gt = sv.ground_truth_from_tolerance(len(query), tolerance=2)
    return [("nordland", target, query, reference, gt) for target in (0.6, 0.7, 0.8)]


def synthetic_sets(n_frames):
    for difficulty in ("medium", "hard"):
        for seed in (0, 1, 2):
            pair = make_traverse_pair(
                n_frames=n_frames, n_features=1024, difficulty=difficulty, random_state=seed
            )
            target = pair.recommended_target_recall
            yield f"{difficulty} s{seed}", target, pair.query, pair.reference, pair.ground_truth


def stability(data_sets, variants, seeds, n_jobs):
    """Print the table; return ``{variant: (spreads, times)}`` per group of data sets."""
    print(
        f"{'data set':<10}{'target':>7}  {'variant':<9}"
        + "".join(f"{'rs=' + str(s):>10}" for s in seeds)
        + f"{'spread':>8}{'margin':>8}  {'gamma':<16}{'noise':>6}{'time':>7}"
    )
    totals = {
        v: {"spread": {}, "noise": [], "margin": [], "sects": [], "time": 0.0} for v in variants
    }
    for name, target, query, reference, gt in data_sets:
        chunks = sv.make_chunks(len(query), size=75, step=5, n_reference=len(reference))
        sweep = sv.sequence_sweep(query, reference, gt, chunks, n_jobs=n_jobs, progress=False)
        windows = chunks.reference_windows(reference)
        for variant in variants:
            sects, cells, margins, gammas, folds, elapsed = [], [], [], [], [], []
            for seed in seeds:
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    report = sv.protocol_from_sweep(
                        sweep,
                        windows,
                        target_recall=target,
                        ablation=False,
                        n_jobs=n_jobs,
                        progress=False,
                        **protocol_options(variant, len(chunks), seed),
                    )
                elapsed.append(time.perf_counter() - start)
                ours = report.row("Ours")
                sects.append(ours.sects)
                cells.append(f"{ours.sects:5.1f}/{ours.median_length:<3g}")
                margins.append(ours.sects - report.curve_at_ours)
                gammas.append(f"{report.tuning['best_params'][GAMMA]:g}")
                folds.append([c["margin"] for c in report.tuning["candidates"]])
            spread = max(sects) - min(sects)
            noise = float(np.std(folds, axis=0).mean())
            totals[variant]["spread"][(name, target)] = spread
            totals[variant]["noise"].append(noise)
            totals[variant]["margin"].append(np.mean(margins))
            totals[variant]["sects"].append(np.mean(sects))
            totals[variant]["time"] += sum(elapsed)
            label = name if variant == variants[0] else ""
            shown_target = f"{target:g}" if variant == variants[0] else ""
            print(
                f"{label:<10}{shown_target:>7}  {variant:<9}"
                + "".join(f"{cell:>10}" for cell in cells)
                + f"{spread:8.1f}{np.mean(margins):+8.1f}  {','.join(gammas):<16}{noise:6.1f}"
                + f"{np.mean(elapsed):6.1f}s",
                flush=True,
            )
    return totals


def summary(totals, variants):
    print()
    base = totals[variants[0]]["time"]
    for variant in variants:
        total = totals[variant]
        spreads = total["spread"]
        nordland = max(
            (v for (name, _), v in spreads.items() if name == "nordland"), default=np.nan
        )
        synthetic = max(
            (v for (name, _), v in spreads.items() if name != "nordland"), default=np.nan
        )
        met = sum(v <= 3 for v in spreads.values())
        print(
            f"{variant:<9} largest spread: Nordland {nordland:4.1f}, synthetic {synthetic:4.1f} "
            f"points, mean {np.mean(list(spreads.values())):.1f}; <= 3 on {met} of "
            f"{len(spreads)} data sets; mean Sects % "
            f"{np.mean(total['sects']):.1f}, margin {np.mean(total['margin']):+.1f}; tuning "
            f"noise {np.mean(total['noise']):.1f}; protocol time {total['time']:5.0f} s "
            f"({total['time'] / base:.2f} x {variants[0]})"
        )


def nordland_size(variants, n_jobs):
    pair = make_traverse_pair(n_frames=11923, n_features=4096, difficulty="medium", random_state=0)
    n_chunks = len(sv.make_chunks(11923, size=75, step=5))
    print(f"\nNordland size (11923 x 4096), whole default paper_protocol, n_jobs={n_jobs}:")
    times = {}
    for variant in variants:
        options = protocol_options(variant, n_chunks, 0)
        report, times[variant] = timed_protocol(pair, n_jobs, **options)
        ours = report.row("Ours")
        pipeline = report.model.estimator_
        nets = pipeline["regress"].nets_
        per_net = np.mean([sum(epoch["dur"] for epoch in net.history) for net in nets])
        selected = int(pipeline["select"].get_support().sum())
        print(
            f"  {variant:<9}{times[variant]:6.1f} s ({times[variant] / times[variants[0]]:.2f} x "
            f"{variants[0]}); Ours {ours.sects:.1f} % at median {ours.median_length:g}, gamma "
            f"{report.tuning['best_params'][GAMMA]:g}; final fit: {len(nets)} network(s) on "
            f"{selected} features, {per_net:.2f} s of training each",
            flush=True,
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3000-frame worlds, no Nordland size")
    parser.add_argument(
        "--variants", nargs="+", choices=list(VARIANTS), default=["before", "after"]
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--n-jobs", type=int, default=-1, help="parallel fits (and sweep)")
    parser.add_argument("--nordland", type=Path, default=NORDLAND, help="summer/ and winter/")
    parser.add_argument("--no-size", action="store_true", help="skip the Nordland-size run")
    args = parser.parse_args()
    n_frames = 3000 if args.quick else 6000
    print(
        f"Ours' Sects %/median length per random_state; synthetic worlds {n_frames} x 1024; "
        f"time: mean protocol_from_sweep (no ablation), n_jobs={args.n_jobs}\n"
    )
    data_sets = [*nordland_sets(args.nordland), *synthetic_sets(n_frames)]
    totals = stability(data_sets, args.variants, args.seeds, args.n_jobs)
    summary(totals, args.variants)
    if not (args.quick or args.no_size):
        nordland_size(args.variants, -1)


if __name__ == "__main__":
    main()
