"""The benchmark over many pairs: Dask workers against the pairs one after another.

Four synthetic pairs (``make_traverse_pair``, 6000 x 1024 by default, medium and hard, two
seeds each) through ``paper_benchmark`` with the protocol's defaults, timed back to back in
the same run, ``--repeats`` times:

- sequential: the pairs one after another in this process, each with ``n_jobs`` threads for
  its sweep and processes for its tuning folds (``--n-jobs``, default 2: both cores of this
  machine; several values time several sequential runs);
- Dask: a ``LocalCluster`` of ``--workers`` processes (default 2) with one thread each, one
  pair per worker at a time; its time includes starting the cluster.

Prints each time, the ratio Dask / sequential (the target: at most 0.7 on two cores), whether
the two give the same tables, the peak memory (RSS) of each worker and of this process, the
size of one pair's descriptors, and the load average before each run (other work on the
machine slows both). The pairs are generated on the workers, so nothing large is shipped.

Run: ``python benchmarks/bench_benchmark.py`` (``--frames 3000`` for a quicker run).
"""

import argparse
import os
import resource
import time

from skvprseq.evaluation import BenchmarkPair, paper_benchmark


def pairs(n_frames, n_features):
    # The worlds' recommended targets (make_traverse_pair): medium 0.7, hard 0.6.
    return [
        BenchmarkPair(
            f"{difficulty} s{seed}",
            target_recall={"medium": 0.7, "hard": 0.6}[difficulty],
            synthetic={
                "n_frames": n_frames,
                "n_features": n_features,
                "difficulty": difficulty,
                "random_state": seed,
            },
        )
        for difficulty in ("medium", "hard")
        for seed in (0, 1)
    ]


def peak_rss_mb():
    """The peak resident memory of this process, in MiB: VmHWM of /proc (Linux), which starts
    anew in a spawned process, where getrusage's ru_maxrss keeps its parent's peak."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def load():
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def sequential(benchmark_pairs, n_jobs):
    print(f"  sequential ({load()}) ...", flush=True)
    began = time.perf_counter()
    result = paper_benchmark(benchmark_pairs, n_jobs=n_jobs, progress=False)
    return result, time.perf_counter() - began


def on_dask(benchmark_pairs, n_workers):
    import dask
    from distributed import Client, LocalCluster

    print(f"  Dask, {n_workers} workers ({load()}) ...", flush=True)
    began = time.perf_counter()
    # As skvprseq benchmark starts its cluster: the dashboard on a free port, no profiler.
    with (
        dask.config.set({"distributed.worker.profile.enabled": False}),
        LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        started = time.perf_counter()
        result = paper_benchmark(benchmark_pairs, client=client, progress=False)
        ran = time.perf_counter() - started
        worker_rss = client.run(peak_rss_mb)
    return result, time.perf_counter() - began, ran, sorted(worker_rss.values())


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=6000)
    parser.add_argument("--features", type=int, default=1024)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--n-jobs", type=int, nargs="+", default=[2], help="sweep threads of the sequential runs"
    )
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    benchmark_pairs = pairs(args.frames, args.features)
    pair_mb = 2 * args.frames * args.features * 4 / 2**20
    print(
        f"4 pairs of {args.frames} x {args.features} (descriptors of one pair: {pair_mb:.0f} "
        f"MB); {os.cpu_count()} cores"
    )
    for repeat in range(1, args.repeats + 1):
        print(f"run {repeat}:")
        serial = {n_jobs: sequential(benchmark_pairs, n_jobs) for n_jobs in args.n_jobs}
        dask, dask_time, dask_run, worker_rss = on_dask(benchmark_pairs, args.workers)
        for n_jobs, (result, serial_time) in serial.items():
            same = [p.report for p in result.pairs] == [p.report for p in dask.pairs]
            print(
                f"  sequential (n_jobs={n_jobs}) {serial_time:6.1f} s; Dask {dask_time:6.1f} s "
                f"({dask_run:.1f} s after the cluster started): ratio "
                f"{dask_time / serial_time:.2f} ({dask_run / serial_time:.2f}); same tables: "
                f"{same}"
            )
        print(
            "  peak RSS (VmHWM): workers "
            + ", ".join(f"{mb:.0f}" for mb in worker_rss)
            + f" MiB; this process {peak_rss_mb():.0f} MiB"
        )
        for name, (result, _) in [
            *((f"sequential n_jobs={n}", r) for n, r in serial.items()),
            ("Dask", (dask, None)),
        ]:
            seconds = ", ".join(f"{p.name} {p.seconds:.0f}" for p in result.pairs)
            print(f"  seconds per pair, {name}: {seconds}")
    print()
    print(dask)


if __name__ == "__main__":
    main()
