"""The coverage promise on short routes: is every promise kept on the test part, or declined?

Routes made from the project's data, each split as the protocol splits it (30 % train, 20 %
validation, 50 % test), per-query outcomes, ``coverage=0.8`` at confidence 0.9, targets 0.6,
0.7 and 0.8:

- ``synthetic``: ``make_traverse_pair`` (medium difficulty, seeds 0-2) cut to 200, 300 and
  400 frames, chunks of 25 frames every 2, tolerance 2 (the walk a new user tried);
- ``corridor``: the 111-frame corridor pair (``../shared/data/corridor``), the same chunks;
- ``nordland``: stretches of 200, 400 and 800 frames of the Nordland half starting at
  frames 100, 500, 900 and 1300 (where they fit), the same chunks; and the whole half at the
  paper's chunks (75 every 5).

Each runs :func:`paper_protocol` as a user would (it chooses the matching on the
calibration part).

The estimator is the paper's pipeline with a ridge regressor in place of the networks (the
promise is the calibrated rows', and the networks would take minutes per route; ``--paper``
uses them). Per route, target and calibrated method, the table gives the calibration part's
independent windows and stretches, what the criterion and the forward check alone say
for the setting used (``old``: the rule without the minimums, promised / declined), what
the report does now, and the test part's Sects %. A
promise is kept when the test part's Sects % is at least ``100 * coverage - 5``.

The last lines say, for every minimum number of windows, how many of the old rule's
promises above it broke: the data behind ``MIN_PROMISE_WINDOWS``.

Run: ``python benchmarks/bench_promise.py`` (about 5 minutes on two cores).
"""

import argparse
import time
import warnings
from pathlib import Path

from sklearn.linear_model import Ridge
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

import skvprseq as sv
from skvprseq.datasets import load_image_folder, make_traverse_pair
from skvprseq.evaluation._report import recommend
from skvprseq.model._coverage import MIN_PROMISE_STRETCHES, MIN_PROMISE_WINDOWS

# The project's data sit in ../shared beside the checkout (or its worktree folder).
_HERE = Path(__file__).resolve().parents[1]
DATA = next(
    (p / "shared" / "data" for p in (_HERE.parent, _HERE.parent.parent) if (p / "shared").is_dir()),
    _HERE.parent / "shared" / "data",
)
TARGETS = (0.6, 0.7, 0.8)
COVERAGE = 0.8
TOLERANCE_POINTS = 5.0
CALIBRATED = ("Fixed (calibrated)", "Ours (calibrated)", "Adaptive (calibrated)")


def ridge_pipeline():
    return Pipeline(
        [
            ("variation", sv.AppearanceVariation()),
            ("select", sv.AMIFeatureSelector(alpha=0.02)),
            ("scale", StandardScaler()),
            ("regress", Ridge()),
        ]
    )


def routes(data):
    """``(name, query, reference, chunk size, step)`` for every route of the benchmark."""
    for seed in range(3):
        pair = make_traverse_pair(400, 256, random_state=seed)
        query, reference = pair.query, pair.reference
        for n_frames in (200, 300, 400):
            yield f"synthetic {n_frames} s{seed}", query[:n_frames], reference[:n_frames], 25, 2
    describe = sv.PatchNormalizedThumbnail().fit_transform
    corridor = data / "corridor"
    if (corridor / "query").is_dir():
        pair = [describe(load_image_folder(corridor / side)) for side in ("query", "ref")]
        yield "corridor 111", *pair, 25, 2
    nordland = data / "nordland"
    if (nordland / "winter").is_dir():
        winter, summer = (describe(load_image_folder(nordland / s)) for s in ("winter", "summer"))
        for n_frames in (200, 400, 800):
            for start in (100, 500, 900, 1300):
                if start + n_frames <= len(winter):
                    stop = start + n_frames
                    name = f"nordland {n_frames} @{start}"
                    yield name, winter[start:stop], summer[start:stop], 25, 2
        yield "nordland half", winter, summer, 75, 5


def measure(name, query, reference, size, step, estimator):
    truth = sv.ground_truth_from_tolerance(len(query), tolerance=2)
    lines = []
    for target in TARGETS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # As a user would run it: the protocol chooses the matching on the calibration part.
            report = sv.paper_protocol(
                query,
                reference,
                truth,
                target_recall=target,
                chunk_size=size,
                step=step,
                per_query=True,
                estimator=estimator(),
                param_grid=None,
                ablation=False,
                coverage=COVERAGE,
                progress=False,
            )
        coverage = report.coverage
        for method, found in coverage["methods"].items():
            old = found["criterion"] >= 100 * COVERAGE - 1e-9 and (
                found["forward"] is None or found["forward"]["kept"] == found["forward"]["n_steps"]
            )
            lines.append(
                {
                    "route": name,
                    "target": target,
                    "method": method,
                    "windows": coverage["n_windows"],
                    "stretches": coverage["n_stretches"],
                    "old": bool(old),
                    "promised": bool(found["promised"]),
                    "test": found["test"],
                    "recommended": recommend(report, recommendable(report))[0],
                }
            )
    return lines


def recommendable(report):
    return [
        n
        for n in ("Fixed (Train Len)", "Ours", "Adaptive (query)", *CALIBRATED)
        if n in report.rows
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA)
    parser.add_argument("--paper", action="store_true", help="the paper's networks, not ridge")
    args = parser.parse_args()
    estimator = sv.paper_pipeline if args.paper else ridge_pipeline
    started = time.perf_counter()
    lines = []
    for route in routes(args.data):
        lines += measure(*route, estimator)
    header = (
        f"{'route':<22}{'target':>7}  {'method':<22}{'windows':>8}{'stretches':>10}  "
        f"{'old':<9}{'now':<9}{'test %':>7}  verdict"
    )
    print(header)
    print("-" * len(header))
    floor = 100 * COVERAGE - TOLERANCE_POINTS
    for line in lines:
        verdict = (
            "declined"
            if not line["promised"]
            else ("kept" if line["test"] >= floor - 1e-9 else "BROKEN")
        )
        line["verdict"] = verdict
        print(
            f"{line['route']:<22}{line['target']:>7g}  {line['method']:<22}"
            f"{line['windows']:>8.1f}{line['stretches']:>10}  "
            f"{'promised' if line['old'] else 'declined':<9}"
            f"{'promised' if line['promised'] else 'declined':<9}{line['test']:>7.1f}  {verdict}"
        )
    broken = [line for line in lines if line["verdict"] == "BROKEN"]
    kept = [line for line in lines if line["verdict"] == "kept"]
    print(
        f"\nNow (at least {MIN_PROMISE_WINDOWS} windows and {MIN_PROMISE_STRETCHES} stretches): "
        f"{len(kept)} promises kept, {len(broken)} broken, "
        f"{len(lines) - len(kept) - len(broken)} declined, of {len(lines)}."
    )
    half = [row for row in lines if row["route"] == "nordland half" and row["target"] == 0.6]
    if half:
        print(
            "Nordland half at target 0.6: "
            + ", ".join(f"{row['method']} {row['verdict']} ({row['test']:.1f} %)" for row in half)
        )
    print("\nThe rule before the minimums, by the calibration part's independent windows:")
    for minimum in (2, 4, 6, 8, 10, 12):
        above = [row for row in lines if row["old"] and row["windows"] >= minimum]
        bad = [row for row in above if row["test"] < floor - 1e-9]
        print(f"  >= {minimum:>2} windows: {len(above):>3} promises, {len(bad):>3} broken")
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
