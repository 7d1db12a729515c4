"""``skvprseq benchmark CONFIG.toml``: the paper's protocol on every pair of a TOML file,
fanned out over Dask, into an output folder that an interrupted run resumes.

The folder is an :class:`OutputFolder` with one more rule: the finished pairs
(``pairs/<name>/``) are kept whatever happens, since they are what a resumed run
(``--resume``) starts from; what else a failed, interrupted or killed run wrote goes, and
what it did not write (a user's notes) stays.
"""

import logging
import os
import shutil
import sys
from contextlib import contextmanager

from ._errors import CommandError
from ._output import MARKER, OutputFolder, _Taken

CONFIG = "benchmark.toml"
TABLES = ("benchmark.json", "benchmark.md", "benchmark.csv")
FIGURES = {
    "delta_sects.png": "Ours minus Fixed (Match Len), Sects % per pair (paper Fig. 4 top)",
    "delta_length.png": "Fixed (Match Sects) minus Ours, median length per pair (Fig. 4 bottom)",
}
# What a benchmark run writes beside pairs/: a failed run removes these, and only these.
WRITTEN = (CONFIG, *TABLES, *FIGURES)
PAIRS = "pairs"
# The local cluster's dashboard address: any free port.
FREE_PORT = ":0"
# How long to wait for an existing scheduler before saying it cannot be reached.
CONNECT_TIMEOUT = "10s"


class BenchmarkFolder(OutputFolder):
    """Claim a benchmark's output folder; on failure, keep the finished pairs.

    Without ``resume`` the folder must be new or empty, as for the other commands. With it,
    the folder may hold an earlier benchmark run (its ``pairs/`` folder), whose finished
    pairs the run keeps, or be the folder of a run that was killed, which is taken over
    (the finished pairs kept).
    """

    TAKE_OVER = "its finished pairs are kept"

    def __init__(self, requested, resume):
        super().__init__(requested, "benchmark")
        self.resume = resume

    def __enter__(self):
        if self.resume and self.requested is None:
            raise CommandError("--resume needs --out DIR, the folder of the run to resume")
        return super().__enter__()

    def _claim_existing(self, folder):
        # A run without --resume must not take up an earlier run's pairs, marked or not.
        if not self.resume and folder.is_dir() and any(folder.iterdir()):
            raise _Taken(
                f"output folder {folder} already exists and is not empty; give --resume to "
                "continue the benchmark run in it"
            )
        super()._claim_existing(folder)

    def _claim_unmarked(self, folder):
        if self.resume and any(folder.iterdir()) and not (folder / PAIRS).is_dir():
            raise CommandError(
                f"--resume: {folder} holds no benchmark run (no {PAIRS}/ folder); "
                "choose the --out of the run to resume"
            )
        self._mark()

    def _remove_partial_output(self):
        """What a run wrote besides the finished pairs (a pair half written is
        :func:`paper_benchmark`'s to remove)."""
        for name in WRITTEN:
            (self.folder / name).unlink(missing_ok=True)
        pairs = self.folder / PAIRS
        if pairs.is_dir() and not any(pairs.iterdir()):
            pairs.rmdir()

    def _remove_output(self):
        self._remove_partial_output()
        (self.folder / MARKER).unlink(missing_ok=True)
        if self._created and not any(self.folder.iterdir()):
            super()._remove_output()  # the folder, and the parents it created


def _distributed():
    try:
        import distributed
    except ImportError:
        raise CommandError(
            'running on Dask needs dask.distributed: pip install "skvprseq[distributed]", or '
            "give --workers 0 to run the pairs one after another in this process"
        ) from None
    return distributed


# Where a user's --scheduler is not a Dask scheduler: the usual mix-up, and what to give.
_WHICH_PORT = (
    "is it a Dask scheduler's address (the scheduler's port, 8786 by default; the dashboard's, "
    "8787, serves web pages)?"
)


def check_scheduler(address):
    """Refuse, in one line and within twice :data:`CONNECT_TIMEOUT`, an ``address`` where no
    Dask scheduler listens.

    Dask bounds the connection but not its handshake: a web server (a dashboard's port)
    reads the handshake and answers nothing, which a client waits for forever, and another
    service's bytes read as a frame length of exbibytes. The connection, the handshake and
    a request for the service's identity get the connection's bound again here.
    """
    import asyncio

    from dask.utils import parse_timedelta
    from distributed.comm import CommClosedError, connect
    from distributed.security import Security

    seconds = parse_timedelta(CONNECT_TIMEOUT)
    unreachable = f"cannot reach the Dask scheduler at {address}"
    # The TLS settings of Dask's configuration, as the client's connection takes them.
    connection_args = Security().get_connection_args("client")

    async def identity():
        comm = await connect(address, timeout=seconds, **connection_args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    silent = CommandError(
        f"{unreachable}: what listens there gave no Dask handshake within {seconds:g} s; "
        f"{_WHICH_PORT}"
    )
    try:
        reply = asyncio.run(asyncio.wait_for(identity(), 2 * seconds))
    except TimeoutError:  # connected, then silent (an OSError, so caught first)
        raise silent from None
    except CommClosedError:
        raise CommandError(
            f"{unreachable}: what listens there closed the connection without a Dask "
            f"handshake; {_WHICH_PORT}"
        ) from None
    except OSError as error:  # refused, or no connection within the bound
        if "handshake" in str(error):
            # Older releases of distributed bound the handshake inside connect: "Timed out
            # during handshake while connecting to ...", whatever the other end sent.
            raise silent from None
        raise CommandError(f"{unreachable}: {error}") from None
    except Exception as error:  # a garbage frame: MemoryError, a decoding error
        raise CommandError(
            f"{unreachable}: what listens there answered in no Dask protocol "
            f"({type(error).__name__}: {error}); {_WHICH_PORT}"
        ) from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise CommandError(
            f"{unreachable}: what listens there is a Dask {kind or 'service'}, not a "
            "scheduler; give the scheduler's address (the one its workers were started with)"
        )


@contextmanager
def dask_client(args, n_pairs):
    """The Dask client of --scheduler, of a local cluster of --workers, or None (--workers 0)."""
    if args.scheduler is not None and args.workers is not None:
        raise CommandError("give --workers (a local cluster) or --scheduler, not both")
    if args.scheduler is not None:
        distributed = _distributed()
        check_scheduler(args.scheduler)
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
    # dashboard, is off. The dashboard itself is on a free port (":0"): dashboard_address=None
    # does not turn it off but falls back to port 8787, and warns "Port 8787 is already in
    # use" when another cluster has it.
    with (
        dask.config.set({"distributed.worker.profile.enabled": False}),
        distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=FREE_PORT,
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
    for name, kind in zip(FIGURES, ("sects", "length")):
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
        args.kept_in = out  # what an interruption leaves: the finished pairs, in out
        shutil.copyfile(args.config, out / CONFIG)
        result = paper_benchmark(
            pairs,
            client=client,
            out=out,
            n_jobs=args.n_jobs,
            progress=False if args.no_progress else None,
        )
        json_table, markdown_table, csv_table = TABLES
        result.to_json(out / json_table)
        (out / markdown_table).write_text(result.to_markdown(), encoding="utf-8")
        result.to_csv(out / csv_table)
        written = [*TABLES, *_figures(out, result)]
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
