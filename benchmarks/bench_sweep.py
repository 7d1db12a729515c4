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
6. City scale (``--city``): a global search (one window holding the whole map) of 3000
   queries against memory-mapped maps of 10^4, 10^5 and 4 x 10^5 frames (128 features,
   lengths 1 and 11), the full search against ``candidates=50``: time, the peak resident
   memory above the loaded process (each run in a fresh process) and the recall of each;
   and the real Nordland half's global search at every length, full against K = 50.

Run: ``python benchmarks/bench_sweep.py`` (add ``--no-scale`` to skip part 2,
``--baseline ../baseline`` for part 3, ``--growth``, ``--routes`` and ``--city`` for parts 4 to
6; ``--city-sizes 10000,100000`` to choose the maps).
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


# The checkout this file belongs to: an installed (or editable) skvprseq elsewhere must not
# stand in for it in the "now" column.
_THIS_CHECKOUT = Path(__file__).resolve().parent.parent


def _run_worker(name, repeat, pythonpath):
    """One workload timed in a fresh process that imports skvprseq from ``pythonpath``."""
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join([str(pythonpath), str(Path(__file__).parent)])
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
    print(f"  {'workload':<42}{'earlier':>9}{'now':>9}{'ratio':>8}  identical  confidence")
    for name in WORKLOADS:
        earlier = _run_worker(name, repeat, Path(baseline).resolve())
        now = _run_worker(name, repeat, _THIS_CHECKOUT)
        ratio = now["seconds"] / earlier["seconds"]
        same = "yes" if now["digest"] == earlier["digest"] else "NO"
        print(
            f"  {name:<42}{earlier['seconds']:8.3f}s{now['seconds']:8.3f}s{ratio:7.2f}x"
            f"  {same:<9}  {_confidence_difference(earlier, now)}"
        )


def _confidence_difference(earlier, now):
    """The largest difference of the two runs' confidences (finite where both are), or "-"
    without per-query outcomes; the workers' files are removed."""
    if not (earlier["confidence"] and now["confidence"]):
        return "-"
    a, b = np.load(earlier["confidence"]), np.load(now["confidence"])
    for path in (earlier["confidence"], now["confidence"]):
        os.remove(path)
    if a.shape != b.shape or not np.array_equal(np.isfinite(a), np.isfinite(b)):
        return "NO (shape or infinities differ)"
    finite = np.isfinite(a)
    return f"max diff {np.abs(a[finite] - b[finite]).max(initial=0.0):.2g}"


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


CITY_QUERIES, CITY_FEATURES, CITY_LENGTHS, CITY_K = 3000, 128, (1, 11), 50


def _city_map(folder, n_reference):
    """A memory-mapped random-walk map of ``n_reference`` frames and 3000 queries revisiting
    the stretch in its middle (much noisier), as ``.npy`` files in ``folder``; their paths."""
    reference_path = Path(folder) / f"map-{n_reference}.npy"
    query_path = Path(folder) / f"queries-{n_reference}.npy"
    if not reference_path.exists():
        reference = np.lib.format.open_memmap(
            reference_path, mode="w+", dtype=np.float32, shape=(n_reference, CITY_FEATURES)
        )
        revisit = np.lib.format.open_memmap(
            Path(folder) / "revisit.npy",
            mode="w+",
            dtype=np.float32,
            shape=(n_reference, CITY_FEATURES),
        )
        random_walk_pair(n_reference, CITY_FEATURES, seed=2, out=(reference, revisit))
        first = _city_first(n_reference)
        np.save(query_path, np.asarray(revisit[first : first + CITY_QUERIES]))
        reference.flush()
        del reference, revisit
        os.remove(Path(folder) / "revisit.npy")
    return query_path, reference_path


def _city_first(n_reference):
    return (n_reference - CITY_QUERIES) // 2


def _resident():
    """This process's resident memory now, in bytes."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _peak_resident():
    """The peak resident memory (VmHWM) since :func:`_reset_peak`, in bytes."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise OSError("no VmHWM in /proc/self/status")


def _reset_peak():
    """Start the peak resident memory afresh (Linux: 5 into clear_refs)."""
    with open("/proc/self/clear_refs", "w") as clear:
        clear.write("5")


def city_worker(spec):
    """One city-scale search in this (fresh) process; print JSON."""
    query_path, reference_path, candidates, index = spec.split(",")
    query = np.load(query_path, mmap_mode="r")
    reference = np.load(reference_path, mmap_mode="r")
    n_reference = len(reference)
    first = _city_first(n_reference)
    truth = sv.ground_truth_from_positions(
        np.arange(first, first + len(query), dtype=float)[:, None],
        np.arange(n_reference, dtype=float)[:, None],
        radius=2.5,
    )
    chunks = sv.Chunks(
        np.array([0]), np.array([0]), len(query), n_reference, len(query), n_reference
    )
    options = {"lengths": CITY_LENGTHS, "progress": False}
    if candidates != "none":
        options["candidates"] = int(candidates)
        options["index"] = index
    _reset_peak()
    loaded = _resident()
    start = time.perf_counter()
    sweep = sv.sequence_sweep(query, reference, truth, chunks, **options)
    seconds = time.perf_counter() - start
    peak = _peak_resident()
    print(
        json.dumps(
            {
                "seconds": seconds,
                "above_loaded": peak - loaded,
                "loaded": loaded,
                "recall": sweep.recall[0].tolist(),
            }
        )
    )


def _run_city(query_path, reference_path, candidates, index="exact"):
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), str(Path(__file__).parent)]
    )
    done = subprocess.run(
        [
            sys.executable,
            __file__,
            "--city-worker",
            f"{query_path},{reference_path},{candidates},{index}",
        ],
        capture_output=True,
        text=True,
        env=environment,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def city(sizes, nordland_folder=None, folder=None, faiss=False):
    """The full global search against the candidate search as the map grows."""
    import tempfile

    print(
        f"\nCity scale: {CITY_QUERIES} queries, {CITY_FEATURES} features, lengths "
        f"{list(CITY_LENGTHS)}, one window holding the whole memory-mapped map, each run in a "
        "fresh process (time; peak resident memory above the process once its inputs are "
        "open; Recall@1 at each length):"
    )
    print(f"  {'map frames':>10}  {'search':<18}{'time':>9}{'memory':>11}  recall")
    with tempfile.TemporaryDirectory(dir=folder) as scratch:
        for n_reference in sizes:
            paths = _city_map(scratch, n_reference)
            full = _run_city(*paths, "none")
            found = _run_city(*paths, CITY_K)
            runs = [("full", full), (f"K = {CITY_K}", found)]
            if faiss:
                runs.append((f"K = {CITY_K}, faiss", _run_city(*paths, CITY_K, "faiss")))
            for label, run in runs:
                print(
                    f"  {n_reference:>10}  {label:<18}{run['seconds']:8.2f}s"
                    f"{run['above_loaded'] / MiB:8.0f} MiB  "
                    + " / ".join(f"{value:.3f}" for value in run["recall"])
                )
            print(
                f"  {'':>10}  {'ratio':<18}{found['seconds'] / full['seconds']:8.2f}x"
                f"  (candidates / full; recall differs by at most "
                f"{max(abs(a - b) for a, b in zip(found['recall'], full['recall'])):.4f})"
            )
            for name in paths:
                os.remove(name)
    pair = nordland_pair() if nordland_folder is None else nordland_pair(nordland_folder)
    if pair is None:
        print("  (the Nordland half is absent: no comparison on real descriptors)")
        return
    query, reference = pair
    n_frames = len(query)
    truth = sv.ground_truth_from_tolerance(n_frames, tolerance=2)
    chunks = sv.make_chunks(n_frames, size=n_frames)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # Nordland's black frames
        full, t_full = timed(sv.sequence_sweep, query, reference, truth, chunks, progress=False)
        found, t_found = timed(
            sv.sequence_sweep,
            query,
            reference,
            truth,
            chunks,
            candidates=CITY_K,
            progress=False,
        )
    difference = 100 * np.abs(found.recall[0] - full.recall[0])
    print(
        f"\nNordland half ({n_frames} x {reference.shape[1]}), global search, lengths "
        f"{full.lengths.tolist()}: full {t_full:.2f} s, K = {CITY_K} {t_found:.2f} s"
    )
    print("  Recall@1 full:      " + " ".join(f"{100 * v:5.1f}" for v in full.recall[0]))
    print(f"  Recall@1 K = {CITY_K}:   " + " ".join(f"{100 * v:5.1f}" for v in found.recall[0]))
    print(f"  largest difference {difference.max():.2f} points")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-scale", action="store_true", help="skip the 120,000-frame run")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many banded runs")
    parser.add_argument("--baseline", help="an earlier checkout to compare with (part 3)")
    parser.add_argument("--growth", action="store_true", help="the growth table (part 4)")
    parser.add_argument("--routes", action="store_true", help="real-route settings (part 5)")
    parser.add_argument("--only-new", action="store_true", help="skip parts 1 and 2")
    parser.add_argument("--city", action="store_true", help="city-scale maps (part 6)")
    parser.add_argument(
        "--city-sizes",
        default="10000,100000,400000",
        help="the map sizes of part 6, comma-separated",
    )
    parser.add_argument("--nordland", help="the Nordland folder (summer/, winter/) of part 6")
    parser.add_argument(
        "--city-faiss",
        action="store_true",
        help="part 6 also with index='faiss' (its default HNSW graph, built in the run)",
    )
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--city-worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.repeat)
        return
    if args.city_worker:
        city_worker(args.city_worker)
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
    if args.city:
        sizes = [int(size) for size in args.city_sizes.split(",")]
        city(sizes, args.nordland, faiss=args.city_faiss)


if __name__ == "__main__":
    main()
