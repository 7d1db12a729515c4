"""Latency of OnlineLocalizer.step, against a naive localizer measured in the same run.

1. Per frame: windows of m = 75 reference frames, 4096 float32 features, lengths up to 21,
   one BLAS thread. The median and 99th percentile of ``step`` for a fixed length 21, the
   query-adaptive selector growing to 21 every frame (its worst case) and the euclidean
   metric, each against the naive localizer: it keeps the last 21 query descriptors and, at
   every frame, recomputes every sequence score of the window from the stored descriptors
   (one matrix product of the 21 query frames against the window's references, then the
   diagonal means). Both must make the same decisions. Also ``step`` with the paper's
   modulator, which predicts a length for every new window (one model call per frame here,
   since the window moves every frame).
2. Scale: a 120,000-frame pair with 1024 features in memory-mapped ``.npy`` files, localized
   frame by frame (``localize``, length 21, windows of 75): frames per second and the peak of
   the memory it allocates (tracemalloc), which must not grow with the traverse.

3. Against an earlier checkout (``--baseline DIR``, e.g. a ``git worktree`` of the main branch
   before a change): the median step of a fixed length 21, the query-adaptive selector, the
   Euclidean metric and the paper's modulator with a new window every frame, each timed in a
   fresh process of either version, and the ratio new / earlier. Real-route settings (five
   velocities, a speed range, contrast enhancement) are timed with this checkout only.

The machine's cores may be shared: each timing is repeated and the quietest run (lowest
median) is printed. Run: ``python benchmarks/bench_online.py`` (``--no-scale`` skips part 2,
``--no-model`` the modulator, ``--baseline ../baseline`` adds part 3).
"""

import argparse
import json
import os
import subprocess
import sys
import time
import tracemalloc
import warnings
from collections import deque
from pathlib import Path

import numpy as np
from _pairs import memory_mapped_pair, random_walk_pair
from threadpoolctl import threadpool_limits

import skvprseq as sv

MiB = 2**20


class NaiveLocalizer:
    """Trailing sequence matching that recomputes everything at every frame (cosine)."""

    def __init__(self, reference, length, exclusion=2):
        self.reference, self.length, self.exclusion = reference, length, exclusion
        self.history = deque(maxlen=length)

    def step(self, descriptor, window):
        start, stop = window
        self.history.append(np.asarray(descriptor, dtype=np.float32))
        queries = np.array(self.history)  # oldest first; the newest is the last row
        queries /= np.linalg.norm(queries, axis=1, keepdims=True)
        n_terms = len(queries)
        lo = max(0, start - (n_terms - 1))
        references = np.array(self.reference[lo:stop], dtype=np.float32)
        references /= np.linalg.norm(references, axis=1, keepdims=True)
        similarity = queries @ references.T
        # Term k of candidate j: query row n_terms - 1 - k against reference j - k.
        k = np.arange(n_terms)[:, None]
        j = np.arange(start, stop)[None, :]
        valid = j - k >= 0
        terms = similarity[n_terms - 1 - k, np.maximum(j - k, 0) - lo]
        scores = (np.where(valid, terms, 0).sum(axis=0) / valid.sum(axis=0)).astype(np.float32)
        best = int(scores.argmax())
        rivals = np.r_[scores[: max(0, best - self.exclusion)], scores[best + self.exclusion + 1 :]]
        confidence = scores[best] - rivals.max() if rivals.size else np.inf
        return start + best, float(confidence)


def time_steps(localizer, query, windows, frames, warmup=25):
    """Per-frame step times in ms (after ``warmup`` frames), and the matched references."""
    times, matches = np.empty(frames), np.empty(frames, dtype=np.int64)
    for t in range(warmup + frames):
        began = time.perf_counter()
        match = localizer.step(query[t], windows[t])
        elapsed = time.perf_counter() - began
        if t >= warmup:
            times[t - warmup] = elapsed * 1e3
            matches[t - warmup] = match[0] if isinstance(match, tuple) else match.reference
    return times, matches


class Control:
    """Constant numpy work of about a step's duration: the machine's own latency noise."""

    def __init__(self, size=600_000):
        self.array = np.random.default_rng(0).random(size, dtype=np.float32)

    def step(self, descriptor, window):
        return int(np.sqrt(self.array).sum() > 0), 0.0


def quietest(make, query, windows, frames, repeat):
    """The run with the lowest median over ``repeat`` runs of a fresh localizer."""
    runs = [time_steps(make(), query, windows, frames) for _ in range(repeat)]
    return min(runs, key=lambda run: np.median(run[0]))


def describe(name, times):
    median, p99 = np.median(times), np.percentile(times, 99)
    print(f"  {name:<44} median {median:6.3f} ms   p99 {p99:6.3f} ms")
    return median


def latency(repeat, frames, with_model):
    n_frames, n_features, size = 4000, 4096, 75
    query, reference = random_walk_pair(n_frames, n_features)
    windows = sv.aligned_windows(n_frames, size=size)
    lengths = np.arange(1, 22, 2)
    print(
        f"Per frame: windows of {size} frames, {n_features} float32 features, lengths up to "
        f"{lengths[-1]}, one BLAS thread; quietest of {repeat} runs of {frames} frames"
    )
    adaptive = sv.QueryAdaptiveLength(1e30).fit(
        np.zeros((1, 1, len(lengths))), np.ones((1, 1, len(lengths)), dtype=bool)
    )
    with threadpool_limits(1):
        naive_times, naive = quietest(
            lambda: NaiveLocalizer(reference, 21), query, windows, frames, repeat
        )
        naive_median = describe("naive (recompute every score each frame)", naive_times)
        control, _ = quietest(Control, query, windows, frames, repeat)
        describe("control: constant numpy work (machine noise)", control)
        settings = {
            "OnlineLocalizer, length 21": {"length": 21},
            "OnlineLocalizer, adaptive, grows to 21": {"selector": adaptive},
            "OnlineLocalizer, length 21, euclidean": {"length": 21, "metric": "euclidean"},
            "OnlineLocalizer, length 21, five velocities": {
                "length": 21,
                "velocities": (0.6, 0.8, 1.0, 1.25, 1.6),
            },
            "OnlineLocalizer, length 21, speed_range (0.6, 1.6)": {
                "length": 21,
                "speed_range": (0.6, 1.6),
            },
            "OnlineLocalizer, length 21, contrast R=10": {"length": 21, "enhance": 10},
        }
        for name, options in settings.items():
            times, matches = quietest(
                lambda options=options: sv.OnlineLocalizer(reference, **options),
                query,
                windows,
                frames,
                repeat,
            )
            median = describe(name, times)
            note = f"{naive_median / median:5.1f}x faster than naive"
            if not any(word in name for word in ("euclidean", "velocities", "speed", "contrast")):
                note += f"; same match as naive in {np.mean(matches == naive):.2%} of frames"
            print(f"  {'':<44} {note}")
        if with_model:
            modulator_latency(query, reference, windows, frames, repeat, naive_median)


def fitted_modulator(query, reference):
    """The paper's modulator, fitted on the first 2000 frames (trailing sequences)."""
    model = sv.paper_pipeline(regress__random_state=0, regress__max_epochs=10)
    n_calibration = 2000
    chunks = sv.make_chunks(n_calibration, size=75, step=5)
    truth = sv.ground_truth_from_tolerance(n_calibration, tolerance=2)
    sweep = sv.sequence_sweep(
        query[:n_calibration],
        reference[:n_calibration],
        truth,
        chunks,
        alignment="trailing",
        progress=False,
    )
    modulator = sv.SeqLengthModulator(model, target_recall=0.7)
    return modulator.fit(chunks.reference_windows(reference[:n_calibration]), sweep.recall)


def modulator_latency(query, reference, windows, frames, repeat, naive_median):
    try:
        modulator = fitted_modulator(query, reference)
    except ImportError:
        print("  (modulator skipped: torch is missing)")
        return
    times, _ = quietest(
        lambda: sv.OnlineLocalizer(reference, selector=modulator), query, windows, frames, repeat
    )
    median = describe("OnlineLocalizer, paper modulator, new window", times)
    print(
        f"  {'':<44} {naive_median / median:5.1f}x faster than naive (the model's prediction "
        "for each new window dominates)"
    )
    # localize predicts the lengths of many windows per model call.
    localizer = sv.OnlineLocalizer(reference, selector=modulator)
    began = time.perf_counter()
    localizer.localize(query[:frames], windows[:frames], progress=False)
    per_frame = 1e3 * (time.perf_counter() - began) / frames
    print(f"  {'localize with the modulator (batched model calls)':<44} {per_frame:.3f} ms a frame")


def scale(n_frames=120_000, n_features=1024):
    with memory_mapped_pair(n_frames, n_features) as (query, reference):
        windows = sv.aligned_windows(n_frames, size=75)
        localizer = sv.OnlineLocalizer(reference, length=21)
        with threadpool_limits(1):
            began = time.perf_counter()
            result = localizer.localize(query, windows, progress=False)
            elapsed = time.perf_counter() - began
            # Again under tracemalloc, which slows every allocation, for the peak.
            tracemalloc.start()
            try:
                localizer.localize(query, windows, progress=False)
                peak = tracemalloc.get_traced_memory()[1]
            finally:
                tracemalloc.stop()
        on_disk = 2 * n_frames * n_features * 4 / MiB
        truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
        recall = np.asarray(truth[np.arange(n_frames), result.reference]).mean()
        print(
            f"Scale: {n_frames} x {n_features} float32, memory-mapped ({on_disk:.0f} MiB on disk), "
            "length 21, windows of 75, one BLAS thread"
        )
        print(f"  {n_frames / elapsed:,.0f} frames/s ({1e3 * elapsed / n_frames:.3f} ms a frame)")
        result_bytes = sum(
            getattr(result, name).nbytes for name in ("reference", "length", "confidence", "score")
        )
        print(
            f"  peak allocated {peak / MiB:.1f} MiB (of which the result, {result_bytes / MiB:.1f} "
            "MiB, is held twice while it is built)"
        )
        print(f"  Recall@1 {recall:.3f}")


# The settings any version of the localizer takes, for part 3.
WORKLOADS = ("length 21", "adaptive, grows to 21", "length 21, euclidean", "modulator, new window")


def worker(name, repeat, frames):
    """The quietest median step of one workload with whatever skvprseq is imported; JSON."""
    n_frames, n_features = 4000, 4096
    query, reference = random_walk_pair(n_frames, n_features)
    windows = sv.aligned_windows(n_frames, size=75)
    lengths = np.arange(1, 22, 2)
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        if name == "length 21":
            make = lambda: sv.OnlineLocalizer(reference, length=21)  # noqa: E731
        elif name == "length 21, euclidean":
            make = lambda: sv.OnlineLocalizer(reference, length=21, metric="euclidean")  # noqa: E731
        elif name == "adaptive, grows to 21":
            adaptive = sv.QueryAdaptiveLength(1e30).fit(
                np.zeros((1, 1, len(lengths))), np.ones((1, 1, len(lengths)), dtype=bool)
            )
            make = lambda: sv.OnlineLocalizer(reference, selector=adaptive)  # noqa: E731
        else:
            modulator = fitted_modulator(query, reference)
            make = lambda: sv.OnlineLocalizer(reference, selector=modulator)  # noqa: E731
        times, matches = quietest(make, query, windows, frames, repeat)
    print(json.dumps({"median": float(np.median(times)), "matches": matches.tolist()}))


def against(baseline, repeat, frames):
    print(f"\nAgainst the checkout in {baseline} (a fresh process each, quietest of {repeat}):")
    print(f"  {'workload':<28}{'earlier':>11}{'now':>11}{'ratio':>8}  same matches")
    for name in WORKLOADS:
        results = []
        for path in (Path(baseline).resolve(), None):
            environment = dict(os.environ)
            environment["PYTHONPATH"] = os.pathsep.join(
                ([str(path)] if path else []) + [str(Path(__file__).parent)]
            )
            done = subprocess.run(
                [
                    sys.executable,
                    __file__,
                    "--worker",
                    name,
                    "--repeat",
                    str(repeat),
                    "--frames",
                    str(frames),
                ],
                capture_output=True,
                text=True,
                env=environment,
                check=True,
            )
            results.append(json.loads(done.stdout.strip().splitlines()[-1]))
        earlier, now = results
        same = np.mean(np.array(earlier["matches"]) == np.array(now["matches"]))
        print(
            f"  {name:<28}{earlier['median']:9.3f}ms{now['median']:9.3f}ms"
            f"{now['median'] / earlier['median']:7.2f}x  {same:.2%}"
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-scale", action="store_true", help="skip the 120,000-frame run")
    parser.add_argument("--no-model", action="store_true", help="skip the paper's modulator")
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing (quietest kept)")
    parser.add_argument("--frames", type=int, default=2000, help="timed frames per run")
    parser.add_argument("--baseline", help="an earlier checkout to compare with (part 3)")
    parser.add_argument("--only-baseline", action="store_true", help="part 3 alone")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.repeat, args.frames)
        return
    if not args.only_baseline:
        latency(args.repeat, args.frames, not args.no_model)
        if not args.no_scale:
            scale()
    if args.baseline:
        against(args.baseline, args.repeat, args.frames)


if __name__ == "__main__":
    main()
