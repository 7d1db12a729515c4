"""Speed and memory of make_traverse_pair at Nordland size, and the required lengths it yields.

Timing: generating a Nordland-size pair (11923 x 4096, float32) against the baseline of
drawing the same number of float32 normal variates (one per output entry, the least any
such generator must do), in the same run. Memory: traced peak (tracemalloc) against the
size of the two output arrays.

Required lengths: for each difficulty and seed, the sweep with the default chunking and
lengths, and the share of chunks per required length at the recommended target.

    python benchmarks/bench_synthetic.py
    python benchmarks/bench_synthetic.py --frames 11923 --features 4096 --seeds 0 1 2
"""

import argparse
import time
import tracemalloc

import numpy as np

from skvprseq import make_chunks, sequence_sweep
from skvprseq.datasets import make_traverse_pair

NORDLAND = (11923, 4096)


def best_of(function, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def bench_generation(repeat):
    n_frames, n_features = NORDLAND
    rng = np.random.default_rng(0)
    baseline = best_of(
        lambda: [rng.standard_normal(NORDLAND, dtype=np.float32) for _ in range(2)], repeat
    )
    ours = best_of(lambda: make_traverse_pair(n_frames, n_features, random_state=0), repeat)
    tracemalloc.start()
    pair = make_traverse_pair(n_frames, n_features, random_state=0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    output = pair.query.nbytes + pair.reference.nbytes
    print(f"Nordland size {n_frames} x {n_features}, best of {repeat}:")
    print(f"  make_traverse_pair        {ours:6.2f} s")
    print(f"  baseline (2 x normals)    {baseline:6.2f} s   ratio {ours / baseline:.2f}")
    print(
        f"  traced peak memory {peak / 2**20:7.0f} MiB for {output / 2**20:.0f} MiB of output "
        f"(ratio {peak / output:.2f})"
    )


def bench_required_lengths(n_frames, n_features, seeds):
    chunks = make_chunks(n_frames)
    print(f"\nRequired lengths, {n_frames} x {n_features}, {len(chunks)} chunks (75, step 5):")
    for difficulty in ("easy", "medium", "hard"):
        for seed in seeds:
            pair = make_traverse_pair(
                n_frames, n_features, difficulty=difficulty, random_state=seed
            )
            sweep = sequence_sweep(
                pair.query, pair.reference, pair.ground_truth, chunks, progress=False
            )
            target = pair.recommended_target_recall
            required = sweep.required_lengths(target)
            counts = [int((required == length).sum()) for length in sweep.lengths]
            never = float((sweep.recall.max(axis=1) < target).mean())
            print(
                f"  {difficulty:6s} seed {seed} target {target:.1f}  lengths "
                f"{sweep.lengths.tolist()} -> {counts}  never reached {never:.0%}"
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--features", type=int, default=1024)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    bench_generation(args.repeat)
    bench_required_lengths(args.frames, args.features, args.seeds)


if __name__ == "__main__":
    main()
