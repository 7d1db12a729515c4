"""``skvprseq benchmark CONFIG.toml``: the paper's protocol on every pair of a TOML file,
fanned out over Dask, into an output folder that an interrupted run resumes.

The folder differs from the other commands' in one rule: the finished pairs
(``pairs/<name>/``) are kept whatever happens, since they are what a resumed run
(``--resume``) starts from; everything else a failed or interrupted run wrote goes.
"""

import logging
import os
import shutil
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from ._errors import CommandError
from ._output import MARKER, _owner_gone, _owner_pid, _owner_text, _signals_held

FIGURES = {
    "delta_sects.png": "Ours minus Fixed (Match Len), Sects % per pair (paper Fig. 4 top)",
    "delta_length.png": "Fixed (Match Sects) minus Ours, median length per pair (Fig. 4 bottom)",
}
PAIRS = "pairs"
# How long to wait for an existing scheduler before saying it cannot be reached.
CONNECT_TIMEOUT = "10s"


class BenchmarkFolder:
    """Claim a benchmark's output folder; on failure, keep only the finished pairs.

    Without ``resume`` the folder must be new or empty, as for the other commands. With it,
    the folder may hold an earlier benchmark run (its ``pairs/`` folder), whose finished
    pairs the run keeps. A marker file, created exclusively, keeps a second run out while
    one writes; a marker whose process is gone is taken over.
    """

    def __init__(self, requested, resume):
        self.requested, self.resume = requested, resume
        self.folder, self._created = None, []

    def __enter__(self):
        if self.resume and self.requested is None:
            raise CommandError("--resume needs --out DIR, the folder of the run to resume")
        folder = Path(self.requested or f"skvprseq-benchmark-{time.strftime('%Y%m%d-%H%M%S')}")
        missing = [path for path in (folder, *folder.parents) if not path.exists()]
        if missing:
            try:
                folder.mkdir(parents=True)
            except OSError as error:
                raise CommandError(f"cannot create the output folder {folder}: {error}") from None
            self._created = missing
        elif not folder.is_dir():
            raise CommandError(f"--out {folder} is a file, not a folder")
        elif not self.resume and any(folder.iterdir()):
            raise CommandError(
                f"output folder {folder} already exists and is not empty; give --resume to "
                "continue the benchmark run in it, or choose another --out"
            )
        elif self.resume and any(folder.iterdir()) and not (folder / PAIRS).is_dir():
            if not (folder / MARKER).exists():
                raise CommandError(
                    f"--resume: {folder} holds no benchmark run (no {PAIRS}/ folder); "
                    "choose the --out of the run to resume"
                )
        self.folder = folder
        self._mark()
        return folder

    def _mark(self):
        marker = self.folder / MARKER
        try:
            descriptor = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            owner = marker.read_text(encoding="utf-8")
            if not _owner_gone(owner):
                raise CommandError(
                    f"output folder {self.folder} is in use: another run (process "
                    f"{_owner_pid(owner)}) is writing it (if no run is, remove {marker})"
                ) from None
            print(
                f"skvprseq benchmark: taking over {self.folder} from process "
                f"{_owner_pid(owner)}, which is gone; its finished pairs are kept",
                file=sys.stderr,
            )
            marker.unlink()
            return self._mark()
        with os.fdopen(descriptor, "w", encoding="utf-8") as file:
            file.write(_owner_text())

    def __exit__(self, kind, error, traceback):
        with _signals_held():
            if kind is not None:
                self._keep_finished_pairs()
            (self.folder / MARKER).unlink(missing_ok=True)
            if kind is not None and self._created and not any(self.folder.iterdir()):
                self.folder.rmdir()
                for parent in self._created[1:]:
                    try:
                        parent.rmdir()  # only while empty
                    except OSError:
                        break
        return False

    def _keep_finished_pairs(self):
        """Remove what the run wrote besides the finished pairs (and a pair half written)."""
        for item in self.folder.iterdir():
            if item.name in (PAIRS, MARKER):
                continue
            shutil.rmtree(item) if item.is_dir() and not item.is_symlink() else item.unlink()
        pairs = self.folder / PAIRS
        if pairs.is_dir():
            for item in pairs.iterdir():
                if item.name.startswith("."):
                    shutil.rmtree(item, ignore_errors=True)
            if not any(pairs.iterdir()):
                pairs.rmdir()


def _distributed():
    try:
        import distributed
    except ImportError:
        raise CommandError(
            'running on Dask needs dask.distributed: pip install "skvprseq[distributed]", or '
            "give --workers 0 to run the pairs one after another in this process"
        ) from None
    return distributed


@contextmanager
def dask_client(args, n_pairs):
    """The Dask client of --scheduler, of a local cluster of --workers, or None (--workers 0)."""
    if args.scheduler is not None and args.workers is not None:
        raise CommandError("give --workers (a local cluster) or --scheduler, not both")
    if args.scheduler is not None:
        distributed = _distributed()
        try:
            client = distributed.Client(args.scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as error:
            raise CommandError(
                f"cannot reach the Dask scheduler at {args.scheduler}: {error}"
            ) from None
        with client:
            yield client
        return
    workers = min(os.cpu_count() or 1, n_pairs) if args.workers is None else args.workers
    if workers == 0:
        yield None
        return
    distributed = _distributed()
    import dask

    # One thread per worker, so that a worker holds one pair at a time and its sweep's BLAS
    # thread has a core (the workers' environment sets OMP/OPENBLAS/MKL_NUM_THREADS=1). The
    # workers' statistical profiler, which samples every thread 100 times a second for the
    # dashboard, is off, as the dashboard is.
    with (
        dask.config.set({"distributed.worker.profile.enabled": False}),
        distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client


def _figures(out, result):
    """The delta bars; without matplotlib, say so and carry on."""
    if not result.pairs:
        return []
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print('figures skipped: matplotlib is missing (pip install "skvprseq[plot]")')
        return []
    from ..plotting import BenchmarkDeltaDisplay

    written = []
    for name, kind in (("delta_sects.png", "sects"), ("delta_length.png", "length")):
        display = BenchmarkDeltaDisplay.from_benchmark(result, kind=kind)
        display.figure_.savefig(out / name, dpi=150, bbox_inches="tight")
        plt.close(display.figure_)
        written.append(name)
    return written


def run_benchmark(args):
    from ..evaluation import load_benchmark_config, paper_benchmark

    # Every pair is checked before the folder is claimed or a worker started.
    pairs = load_benchmark_config(args.config)
    with BenchmarkFolder(args.out, args.resume) as out, dask_client(args, len(pairs)) as client:
        shutil.copyfile(args.config, out / "benchmark.toml")
        result = paper_benchmark(
            pairs,
            client=client,
            out=out,
            n_jobs=args.n_jobs,
            progress=False if args.no_progress else None,
        )
        result.to_json(out / "benchmark.json")
        (out / "benchmark.md").write_text(result.to_markdown(), encoding="utf-8")
        result.to_csv(out / "benchmark.csv")
        written = ["benchmark.json", "benchmark.md", "benchmark.csv", *_figures(out, result)]
    print(result)
    for pair in result.pairs:
        for warning in pair.warnings:
            print(f"skvprseq: warning: pair {pair.name!r}: {warning}", file=sys.stderr)
    kept = f", {len(result.resumed)} of them kept from the earlier run" if result.resumed else ""
    print(f"\nwrote {', '.join(written)} and {PAIRS}/ ({len(result.pairs)} pairs{kept}) to {out}/")
    if result.failures:
        from ._main import debugging

        for failure in result.failures:
            if debugging(args) and failure.traceback:
                print(failure.traceback, file=sys.stderr)
            print(
                f"skvprseq benchmark: pair {failure.name!r} failed: {failure.error}",
                file=sys.stderr,
            )
        print(
            f"skvprseq benchmark: {len(result.failures)} of {len(pairs)} pairs failed; fix "
            f"them and run again with --resume --out {out} to run only those",
            file=sys.stderr,
        )
        return 1
    return 0
