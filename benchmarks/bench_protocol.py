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
3. Coverage: the same worlds through ``paper_protocol(..., coverage=0.8,
   confidence_level=0.9)``, calibrated on the first half of each route and tested on the
   second (held-out stretches): each calibrated method's test Sects % and median length under
   the rule before (the cheapest setting whose calibration Sects % reaches 100 c), the
   bootstrap bound alone, a binomial bound, the worst stretch alone and the package's rule
   (bound and worst stretch), its criterion and forward check, and the per-query probability
   rule (isotonic P(correct) per length) against the threshold rule.
4. Time: the whole protocol (generation excluded: sweep, tuning, fits, report) on an
   11923 x 4096 pair.

Run: ``python benchmarks/bench_protocol.py`` (``--quick`` for 3000-frame worlds and no
Nordland run; ``--n-jobs -1`` for parallel fits; ``--parts adaptive`` for part 2 alone).
"""

import argparse
import copy
import time
import warnings

import numpy as np
from _pairs import nordland_pair
from scipy.stats import beta
from sklearn.isotonic import IsotonicRegression

import skvprseq as sv
from skvprseq.datasets import make_traverse_pair
from skvprseq.model._coverage import (
    choose_by_bound,
    choose_setting,
    coverage_bound,
    worst_stretch,
)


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
# The knob each calibrated method's coverage_ chooses.
SETTING = {"Fixed (calibrated)": "length_", "Ours (calibrated)": "offset_"}


def _test_sects(report, model, test_windows):
    """``(Sects %, median length)`` of a length rule on the report's test chunks."""
    score = {"lengths": report.lengths, "target_recall": report.target_recall}
    if isinstance(model, sv.QueryAdaptiveLength):
        lengths = model.predict(report.sweep.confidence[-len(report.test_recall) :])
        return sv.sects_score(report.test_correct, lengths, **score), float(np.median(lengths))
    lengths = model.predict(test_windows)
    return sv.sects_score(report.test_recall, lengths, **score), float(np.median(lengths))


def binomial_bound(met, block_size, confidence_level):
    """The other candidate bound: Clopper-Pearson on the effective number of independent
    windows, ``n_chunks / block_size``, with the share of them meeting the target."""
    n_windows = met.shape[1] / block_size
    hits = met.mean(axis=1) * n_windows
    lower = beta.ppf(1 - confidence_level, np.maximum(hits, 1e-12), n_windows - hits + 1)
    return 100.0 * np.where(hits > 0, lower, 0.0)


def rule_on_test(report, name, test_windows, rule):
    """Choose the setting of ``name`` with ``rule`` on the method's own calibration table,
    and score it on the test part. The rules: "point" (calibration Sects % >= 100 c, the rule
    before), "bootstrap" (the block-bootstrap bound alone), "binomial"
    (:func:`binomial_bound`), "worst" (every stretch of the calibration part >= 100 c) and
    "package" (the bootstrap bound and the worst stretch, the package's rule)."""
    model = report.models[name]
    record, asked = model.coverage_, report.coverage["asked"]
    met, cost, block = record["met"], record["chunk_length"], record["block_size"]
    level = report.coverage["confidence_level"]
    criterion = {
        "point": lambda: 100.0 * met.mean(axis=1),
        "bootstrap": lambda: coverage_bound(met, block_size=block, confidence_level=level),
        "binomial": lambda: binomial_bound(met, block, level),
        "worst": lambda: worst_stretch(met, block),
        "package": lambda: choose_setting(
            met, cost, asked, block_size=block, confidence_level=level
        )[2],
    }[rule]()
    best, _ = choose_by_bound(criterion, met, cost, asked)
    chosen = copy.copy(model)
    setattr(chosen, SETTING.get(name, "threshold_"), record["settings"][best].item())
    return _test_sects(report, chosen, test_windows)


def probability_rule(report):
    """The per-query probability of being right: per length, isotonic regression of
    ``correct`` on the summed evidence of the calibration chunks; each query stops at the
    shortest length whose probability reaches a level, chosen as the threshold is (the
    cheapest level whose lower bound reaches the coverage). ``(Sects %, median length)``."""
    sweep, lengths = report.sweep, report.lengths
    n_test = len(report.test_recall)
    evidence = np.nan_to_num(
        sweep.confidence * lengths, posinf=np.finfo(np.float32).max, neginf=0.0
    )
    calibration = slice(0, len(sweep.recall) - n_test)
    probability = np.empty(evidence.shape)
    for column in range(len(lengths)):
        isotonic = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip")
        isotonic.fit(
            evidence[calibration, :, column].ravel(),
            sweep.correct[calibration, :, column].ravel(),
        )
        probability[..., column] = isotonic.predict(evidence[..., column].ravel()).reshape(
            evidence.shape[:2]
        )
    promise = report.coverage
    rule = sv.QueryAdaptiveLength(
        target_recall=report.target_recall,
        lengths=lengths,
        coverage=promise["asked"],
        confidence_level=promise["confidence_level"],
        block_size=promise["block_size"],
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        rule.fit(probability[calibration], sweep.correct[calibration])
    chosen = rule.predict(probability[-n_test:])
    score = {"lengths": lengths, "target_recall": report.target_recall}
    return sv.sects_score(report.test_correct, chosen, **score), float(np.median(chosen))


RULES = ("point", "bootstrap", "binomial", "worst", "package")


def held_out_header():
    cell = " ".join(f"{rule[:5]:>10}" for rule in RULES) + f" {'b&w':>5} {'fwd':>4}"
    header = f"{'route':<16}{'target':>6}  " + "  ".join(
        f"{name.split()[0] + ':':<9}{cell}" for name in CALIBRATED
    )
    header += f"  {'P(correct)':>10}"
    print(header)
    print("-" * len(header))


def held_out_line(label, report, test_windows, tally):
    """One route's line: per calibrated method, the test Sects % @ median length of each rule,
    the package's calibration bound and forward check (``*``: the report says beforehand that
    the coverage is not promised), then the probability rule; ``tally`` collects the counts."""
    promise = report.coverage
    asked = 100 * promise["asked"]
    cells = []
    for name in CALIBRATED:
        if name not in promise["methods"]:
            cells.append(f"{name.split()[0] + ':':<9}{'(not fitted)':>71}")
            continue
        found = promise["methods"][name]
        forward = found["forward"]
        steps = "-" if forward is None else f"{forward['kept']}/{forward['n_steps']}"
        results = {rule: rule_on_test(report, name, test_windows, rule) for rule in RULES}
        cells.append(
            f"{name.split()[0] + ':':<9}"
            + " ".join(f"{sects:5.1f} @{length:<3g}" for sects, length in results.values())
            + f" {found['criterion']:5.1f} {steps:>4}{'' if found['promised'] else '*':1}"
        )
        for rule, (sects, _) in results.items():
            tally[rule].append(sects >= asked - 5)
        tally["declared"].append(results["package"][0] >= asked - 5 or not found["promised"])
    fixed, adaptive = report.row("Fixed (calibrated)"), report.row("Adaptive (calibrated)")
    tally["adaptive"].append(
        adaptive.sects >= fixed.sects - 3 and adaptive.median_length <= fixed.median_length
    )
    probability = probability_rule(report)
    tally["probability"].append(probability[0] - adaptive.sects)
    print(
        f"{label:<16}{report.target_recall:>6g}  "
        + "  ".join(cells)
        + f"  {probability[0]:5.1f} @{probability[1]:<3g}",
        flush=True,
    )


def new_tally():
    return {key: [] for key in (*RULES, "declared", "adaptive", "probability")}


def held_out_summary(tally):
    n = len(tally["point"])
    met = ", ".join(f"{rule} {sum(tally[rule])}" for rule in RULES)
    print(
        f"\nCalibrated methods meeting the target on at least 100 c - 5 % of the test chunks, "
        f"of {n}: {met}; with the package's rule, met or declined beforehand (*): "
        f"{sum(tally['declared'])}. Adaptive (calibrated) within 3 points of Fixed "
        f"(calibrated) at a median length no longer: {sum(tally['adaptive'])} of "
        f"{len(tally['adaptive'])}. P(correct) rule minus Adaptive (calibrated), Sects %: "
        f"mean {np.mean(tally['probability']):+.1f} "
        f"({', '.join(f'{d:+.1f}' for d in tally['probability'])})."
    )


def coverage(n_frames, n_features, seeds, n_jobs, asked=0.8, confidence_level=0.9):
    print(
        f"\nCoverage {asked:g} at confidence {confidence_level:g} on the same worlds, calibrated "
        "on the first half of each route, tested on the second: per calibrated method, the test "
        "Sects % @ median length of each rule (point: calibration Sects % >= 100 c, the rule "
        "before; boots: the bootstrap bound; binom: Clopper-Pearson on the independent "
        "windows; worst: every one of 4 calibration stretches >= 100 c; packa: the bound and "
        "the worst stretch, the package's rule), the calibration criterion (b&w: the smaller "
        "of bound and worst stretch) and the forward steps kept (*: not promised); last, the "
        "per-query probability rule (isotonic P(correct) per length)"
    )
    held_out_header()
    tally = new_tally()
    for difficulty in ("medium", "hard"):
        for seed in seeds:
            pair = make_traverse_pair(
                n_frames=n_frames, n_features=n_features, difficulty=difficulty, random_state=seed
            )
            report, _ = timed_protocol(
                pair, n_jobs, coverage=asked, confidence_level=confidence_level, ablation=False
            )
            windows = report.sweep.chunks.reference_windows(pair.reference)
            test_windows = windows[-len(report.test_recall) :]
            held_out_line(f"{difficulty} s{seed}", report, test_windows, tally)
    held_out_summary(tally)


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
