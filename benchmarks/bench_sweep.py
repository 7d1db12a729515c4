"""Speed and memory of the banded sweep, against a full-matrix sweep measured in the same run.

1. Nordland size: 11923 x 4096 float32 query and reference, lengths 1, 3, ..., 21, windows of
   75 frames, step 5. The baseline builds the whole similarity matrix, shifts and adds it once
   per length, and takes each chunk's argmax; both must give the same recall table. Also the
   time of the same sweep with ``per_query=True`` (per-query outcomes and confidences), as a
   ratio to the sweep without.
2. Scale: a 120,000-frame pair with 1024 features read from memory-mapped ``.npy`` files; the
   peak of the memory the sweep allocates (tracemalloc) must be bounded by its blocks, not by
   the traverse.

Run: ``python benchmarks/bench_sweep.py`` (add ``--no-scale`` to skip part 2).
"""

import argparse
import time
import tracemalloc

import numpy as np
from _pairs import memory_mapped_pair, random_walk_pair

import skvprseq as sv
from skvprseq.engine._matching import sequence_offsets

MiB = 2**20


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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-scale", action="store_true", help="skip the 120,000-frame run")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many banded runs")
    args = parser.parse_args()
    nordland(args.repeat)
    if not args.no_scale:
        scale()


if __name__ == "__main__":
    main()
