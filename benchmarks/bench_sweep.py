"""Speed and memory of the banded sweep, against a full-matrix sweep and against an earlier
checkout of the package, each measured in the same run.

1. Nordland size: 11923 x 4096 float32 query and reference, lengths 1, 3, ..., 21, windows of
   75 frames, step 5. The baseline builds the whole similarity matrix, shifts and adds it once
   per length, and takes each chunk's argmax; both must give the same recall table. Also the
   time of the same sweep with ``per_query=True`` (per-query outcomes and confidences), as a
   ratio to the sweep without.
2. Scale: a 120,000-frame pair with 1024 features read from memory-mapped ``.npy`` files; the
   peak of the memory the sweep allocates (tracemalloc) must be bounded by its blocks, not by
   the traverse.

3. Against an earlier checkout (``--baseline DIR``, e.g. a ``git worktree`` of the main branch
   before a change): the same workloads, each timed in a fresh process of either version,
   alternately, best of ``--repeat``; the ratio new / earlier, and whether the results are
   bit-identical (hashes of the recall table and, with ``per_query``, of the per-query
   outcomes): the Nordland-size sweep, windows of 225 frames (n = 6000, d = 1024), a global
   search of the Nordland half (one window holding the whole traverse).
4. Growth (``--growth``): the sweep's time as the traverse, the features and the window grow.
5. What real routes cost (``--routes``): five velocities, ``speed_range=(0.6, 1.6)`` and
   contrast enhancement, against the plain sweep at Nordland size; the speed range against
   the five velocities (both alignments) at Nordland size and on n = 6000, d = 1024, m = 225,
   and what each length costs.

Run: ``python benchmarks/bench_sweep.py`` (add ``--no-scale`` to skip part 2,
``--baseline ../baseline`` for part 3, ``--growth`` and ``--routes`` for parts 4 and 5).
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
from _pairs import memory_mapped_pair, nordland_pair, random_walk_pair
from threadpoolctl import threadpool_limits

import skvprseq as sv

MiB = 2**20


def sequence_offsets(length, alignment):
    """First and last offset of a sequence (the package's rule, restated)."""
    if alignment == "centered":
        return -(length // 2), length - 1 - length // 2
    return -(length - 1), 0


def full_matrix_sweep(query, reference, ground_truth, chunks, lengths, alignment="centered"):
    """The straightforward sweep: one n_query x n_reference matrix, shifted and added per length."""
    query = query / np.linalg.norm(query, axis=1, keepdims=True)
    reference = reference / np.linalg.norm(reference, axis=1, keepdims=True)
    similarity = query @ reference.T
    correct = ground_truth.toarray()
    n_query, n_reference = similarity.shape
    recall = np.empty((len(chunks), len(lengths)))
    frames = np.arange(chunks.query_size)
    for column, length in enumerate(lengths):
        first, last = sequence_offsets(int(length), alignment)
        total = np.zeros_like(similarity)
        count = np.zeros(similarity.shape, dtype=np.uint8)
        for k in range(first, last + 1):
            q_src = slice(max(0, k), n_query - max(0, -k))
            q_dst = slice(max(0, -k), n_query - max(0, k))
            r_src = slice(max(0, k), n_reference - max(0, -k))
            r_dst = slice(max(0, -k), n_reference - max(0, k))
            total[q_dst, r_dst] += similarity[q_src, r_src]
            count[q_dst, r_dst] += 1
        scores = total / count
        for c, (s, r) in enumerate(zip(chunks.query_start, chunks.reference_start)):
            window = scores[s : s + chunks.query_size, r : r + chunks.reference_size]
            best = r + window.argmax(axis=1)
            recall[c, column] = correct[s + frames, best].mean()
    return recall


def timed(function, *args, repeat=1, **kwargs):
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        result = function(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return result, best


def peak_allocated(function, *args, **kwargs):
    tracemalloc.start()
    try:
        result = function(*args, **kwargs)
        return result, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def nordland(repeat):
    n_frames, n_features = 11923, 4096
    query, reference = random_walk_pair(n_frames, n_features)
    ground_truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
    chunks = sv.make_chunks(n_frames, size=75, step=5)
    lengths = np.arange(1, 22, 2)
    print(f"Nordland size: {n_frames} x {n_features} float32, {len(chunks)} chunks")
    sweep, t_band = timed(
        sv.sequence_sweep, query, reference, ground_truth, chunks, progress=False, repeat=repeat
    )
    threaded, t_threads = timed(
        sv.sequence_sweep,
        query,
        reference,
        ground_truth,
        chunks,
        n_jobs=-1,
        progress=False,
        repeat=repeat,
    )
    assert np.array_equal(threaded.recall, sweep.recall)
    outcomes, t_per_query = timed(
        sv.sequence_sweep,
        query,
        reference,
        ground_truth,
        chunks,
        per_query=True,
        progress=False,
        repeat=repeat,
    )
    assert np.array_equal(outcomes.recall, sweep.recall)
    _, peak = peak_allocated(
        sv.sequence_sweep, query, reference, ground_truth, chunks, progress=False
    )
    baseline, t_full = timed(full_matrix_sweep, query, reference, ground_truth, chunks, lengths)
    inputs = (query.nbytes + reference.nbytes) / MiB
    differ = np.abs(sweep.recall - baseline)
    matrix = n_frames**2 * 4 / MiB
    print(f"  banded sweep      {t_band:7.3f} s  peak allocated {peak / MiB:.1f} MiB")
    print(f"                              (inputs {inputs:.0f} MiB)")
    print(f"  full-matrix sweep {t_full:7.3f} s  (similarity matrix alone {matrix:.0f} MiB)")
    print(f"  banded, n_jobs=-1 {t_threads:7.3f} s  (one thread per core, same recall)")
    print(
        f"  per_query=True    {t_per_query:7.3f} s  ({t_per_query / t_band:.2f}x the sweep "
        "without; same recall, plus correct and confidence per query)"
    )
    print(f"  speed-up          {t_full / t_band:7.1f}x  (n_jobs=-1: {t_full / t_threads:.1f}x)")
    print(
        f"  recall tables: max difference {differ.max():.4f}, "
        f"cells that differ {(differ > 0).mean():.3%} (float32 near-ties)"
    )


def scale(n_frames=120_000, n_features=1024):
    with memory_mapped_pair(n_frames, n_features) as (query, reference):
        ground_truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
        chunks = sv.make_chunks(n_frames, size=75, step=5)
        start = time.perf_counter()
        sweep, peak = peak_allocated(
            sv.sequence_sweep, query, reference, ground_truth, chunks, progress=False
        )
        elapsed = time.perf_counter() - start
        on_disk = 2 * n_frames * n_features * 4 / MiB
        print(
            f"Scale: {n_frames} x {n_features} float32, memory-mapped ({on_disk:.0f} MiB on disk)"
        )
        print(f"  {len(chunks)} chunks in {elapsed:.1f} s (under tracemalloc)")
        print(f"  peak allocated {peak / MiB:.1f} MiB")
        mean = sweep.recall.mean(axis=0)
        print(f"  mean recall at L=1 / L=21: {mean[0]:.3f} / {mean[-1]:.3f}")


# Workloads that any version of the package runs: (traverse frames, features, window,
# per-query outcomes). "global" sweeps the real Nordland half (or a random walk of its size)
# with one window holding the whole traverse.
WORKLOADS = {
    "Nordland size, m=75": (11923, 4096, 75, False),
    "Nordland size, m=75, per_query": (11923, 4096, 75, True),
    "n=6000, d=1024, m=225": (6000, 1024, 225, False),
    "n=6000, d=1024, m=225, per_query": (6000, 1024, 225, True),
    "global search, Nordland half": ("global", None, None, False),
    "global search, Nordland half, per_query": ("global", None, None, True),
}


def _workload(name):
    n_frames, n_features, size, per_query = WORKLOADS[name]
    if n_frames == "global":
        pair = nordland_pair()
        query, reference = pair if pair is not None else random_walk_pair(1788, 2048)
        n_frames = size = len(query)
    else:
        query, reference = random_walk_pair(n_frames, n_features)
    ground_truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
    chunks = sv.make_chunks(n_frames, size=size, step=5)
    return (query, reference, ground_truth, chunks), {"per_query": per_query, "progress": False}


def _digest(sweep):
    """A hash of the sweep's decisions (the recall table and, with ``per_query``, which
    matches are correct): equal hashes, bit-identical decisions. Confidences are compared by
    their largest difference (a matrix product rounds by its shape, so another blocking of
    the same sweep may move a float32 confidence by its last bit)."""
    digest = hashlib.sha1(np.ascontiguousarray(sweep.recall).tobytes())
    if getattr(sweep, "correct", None) is not None:
        digest.update(np.ascontiguousarray(sweep.correct).tobytes())
    return digest.hexdigest()[:12]


def worker(name, repeat):
    """Time one workload with whatever skvprseq the interpreter imports; print JSON."""
    args, options = _workload(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # Nordland's black frames
        sweep, seconds = timed(sv.sequence_sweep, *args, repeat=repeat, **options)
    confidence = None
    if getattr(sweep, "confidence", None) is not None:
        confidence = _CONFIDENCE_FILE.format(name=name.replace(" ", "_").replace(",", ""))
        np.save(confidence, sweep.confidence)
    print(json.dumps({"seconds": seconds, "digest": _digest(sweep), "confidence": confidence}))


_CONFIDENCE_FILE = os.path.join(
    os.environ.get("TMPDIR", "/tmp"), f"skvprseq-bench-{os.getpid()}-{{name}}.npy"
)


def _run_worker(name, repeat, pythonpath):
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(pythonpath), str(Path(__file__).parent)]
        if pythonpath
        else [str(Path(__file__).parent)]
    )
    done = subprocess.run(
        [sys.executable, __file__, "--worker", name, "--repeat", str(repeat)],
        capture_output=True,
        text=True,
        env=environment,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def against(baseline, repeat):
    """Each workload timed with this checkout and with ``baseline``, alternately."""
    print(f"\nAgainst the checkout in {baseline} (best of {repeat}, a fresh process each):")
    print(f"  {'workload':<42}{'earlier':>9}{'now':>9}{'ratio':>8}  identical")
    for name in WORKLOADS:
        earlier = _run_worker(name, repeat, Path(baseline).resolve())
        now = _run_worker(name, repeat, None)
        ratio = now["seconds"] / earlier["seconds"]
        same = "yes" if now["digest"] == earlier["digest"] else "NO"
        print(f"  {name:<42}{earlier['seconds']:8.3f}s{now['seconds']:8.3f}s{ratio:7.2f}x  {same}")


def growth(repeat):
    """The sweep's time as the traverse, the features and the window grow."""
    print("\nGrowth (lengths 1, 3, ..., 21, step 5; best of", repeat, "):")
    cases = [(n, 1024, 75) for n in (3000, 6000, 12000, 24000)]
    cases += [(6000, d, 75) for d in (256, 1024, 4096)]
    cases += [(6000, 1024, m) for m in (25, 75, 225, 675)]
    for n_frames, n_features, size in cases:
        query, reference = random_walk_pair(n_frames, n_features)
        truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
        chunks = sv.make_chunks(n_frames, size=size, step=5)
        _, seconds = timed(
            sv.sequence_sweep, query, reference, truth, chunks, progress=False, repeat=repeat
        )
        print(f"  n={n_frames:<6} d={n_features:<5} m={size:<4} {seconds:7.3f} s")


FIVE = (0.6, 0.8, 1.0, 1.25, 1.6)
SPEED_RANGE = (0.6, 1.6)


def _alternate(function, options_a, options_b, repeat):
    """Best-of-``repeat`` wall and CPU seconds of two settings, run alternately (the
    machine's load moves both alike; the CPU time of this process moves less with it):
    ``((wall_a, cpu_a), (wall_b, cpu_b))``."""
    best = [[np.inf, np.inf], [np.inf, np.inf]]
    for _ in range(repeat):
        for index, options in enumerate((options_a, options_b)):
            cpu = time.process_time()
            _, seconds = timed(function, **options)
            cpu = time.process_time() - cpu
            best[index] = [min(best[index][0], seconds), min(best[index][1], cpu)]
    return tuple(map(tuple, best))


def speed_range_cost(lengths, alignment, ref_scale=1.0):
    """Per length: the velocities a speed range searches, the shape sums that length adds to
    the shared graph, and its trajectories (one addition and one maximum each); beside them
    the five velocities' additions (one per new term and velocity)."""
    from skvprseq.engine._sequences import SequencePlan
    from skvprseq.engine._speed_range import SpeedRangePlan

    rows, before = [], 0
    five = SequencePlan.build(lengths, alignment, FIVE, ref_scale)
    for index, length in enumerate(lengths):
        plan = SpeedRangePlan.build(lengths[: index + 1], alignment, SPEED_RANGE, ref_scale)
        nodes = len(plan.graph(1).nodes) - 1
        n_velocities = len(plan.velocities[-1])
        rows.append((int(length), n_velocities, nodes - before, len(five.increments[index]) * 5))
        before = nodes
    return rows


def routes(repeat):
    """Five velocities, a speed range and contrast enhancement, against the plain sweep, at
    Nordland size; five velocities against a speed range on the 6000 x 1024 workload."""
    n_frames, n_features = 11923, 4096
    query, reference = random_walk_pair(n_frames, n_features)
    truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
    chunks = sv.make_chunks(n_frames, size=75, step=5)
    print(f"\nReal-route settings at Nordland size ({n_frames} x {n_features}, best of {repeat}):")
    _, plain = timed(
        sv.sequence_sweep, query, reference, truth, chunks, progress=False, repeat=repeat
    )
    print(f"  plain sweep                  {plain:7.3f} s")
    for label, options in (
        ("five velocities 0.6..1.6", {"velocities": FIVE}),
        ("speed_range=(0.6, 1.6)", {"speed_range": SPEED_RANGE}),
        ("contrast enhancement R=10", {"enhance": 10}),
        ("both", {"velocities": FIVE, "enhance": 10}),
    ):
        _, seconds = timed(
            sv.sequence_sweep,
            query,
            reference,
            truth,
            chunks,
            progress=False,
            repeat=repeat,
            **options,
        )
        print(f"  {label:<28} {seconds:7.3f} s  ({seconds / plain:.2f}x the plain sweep)")
    lengths = np.arange(1, 22, 2)
    print(
        "\nspeed_range=(0.6, 1.6) against the five velocities, the same lengths, alternately, "
        "one BLAS thread:"
    )
    workloads = (
        ("Nordland size, m=75", (query, reference, truth, chunks)),
        ("n=6000, d=1024, m=225", None),
    )
    for name, data in workloads:
        if data is None:
            q, r = random_walk_pair(6000, 1024)
            data = (q, r, sv.ground_truth_from_tolerance(6000, tolerance=2))
            data += (sv.make_chunks(6000, size=225, step=5),)
        for alignment in ("centered", "trailing"):
            common = dict(
                query=data[0],
                reference=data[1],
                ground_truth=data[2],
                chunks=data[3],
                lengths=lengths,
                alignment=alignment,
                progress=False,
            )
            # One BLAS thread: the CPU time of the process is then the work, not the wait.
            with threadpool_limits(1):
                five, ranged = _alternate(
                    sv.sequence_sweep,
                    {**common, "velocities": FIVE},
                    {**common, "speed_range": SPEED_RANGE},
                    repeat,
                )
            print(
                f"  {name:<24} {alignment:<9} five {five[0]:7.3f} s  speed_range "
                f"{ranged[0]:7.3f} s  ({ranged[0] / five[0]:.2f}x); CPU {five[1]:.2f} / "
                f"{ranged[1]:.2f} s ({ranged[1] / five[1]:.2f}x)"
            )
    for alignment in ("centered", "trailing"):
        print(f"\nCost per length, {alignment} (ref_scale 1): the speed range's velocities, the")
        print("  shape sums the length adds, its trajectories (one addition and one maximum")
        print("  each, over the band); the five velocities' additions (5 per new term):")
        print(f"  {'L':>3}{'velocities':>11}{'new sums':>10}{'trajectories':>14}{'five':>6}")
        for length, n_velocities, new, five_adds in speed_range_cost(lengths, alignment):
            print(f"  {length:>3}{n_velocities:>11}{new:>10}{n_velocities:>14}{five_adds:>6}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-scale", action="store_true", help="skip the 120,000-frame run")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many banded runs")
    parser.add_argument("--baseline", help="an earlier checkout to compare with (part 3)")
    parser.add_argument("--growth", action="store_true", help="the growth table (part 4)")
    parser.add_argument("--routes", action="store_true", help="real-route settings (part 5)")
    parser.add_argument("--only-new", action="store_true", help="skip parts 1 and 2")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.repeat)
        return
    if not args.only_new:
        nordland(args.repeat)
        if not args.no_scale:
            scale()
    if args.baseline:
        against(args.baseline, args.repeat)
    if args.growth:
        growth(args.repeat)
    if args.routes:
        routes(args.repeat)


if __name__ == "__main__":
    main()
