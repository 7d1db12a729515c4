"""The paper's protocol on many traverse pairs, in this process or fanned out over a Dask
cluster; each finished pair is kept in the output folder, so that a run resumes where it
stopped."""

import hashlib
import json
import os
import shutil
import traceback
import warnings
from dataclasses import replace
from pathlib import Path
from time import perf_counter
from uuid import uuid4

import joblib
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from ... import __version__
from ..._compat import validate_params
from ..._constraints import N_JOBS, PATH
from .._protocol import paper_protocol
from ._pairs import check_pairs
from ._table import BenchmarkResult, PairFailure, PairResult

# What a pair goes through, as its progress bar shows it.
STAGES = ("queued", "reading", "protocol", "metrics", "done")
# Where the finished pairs are kept in the output folder, one folder per pair.
PAIRS_FOLDER = "pairs"
RECORD = "pair.json"
REPORT = "report.md"


def fingerprint(pair):
    """A hash of the pair's definition, the stamps of its files and the package version."""
    return joblib.hash((pair, pair.stamps(), __version__))


def run_pair(pair, fingerprint, *, n_jobs=None, notify=None):
    """The protocol on one pair: its :class:`PairResult`, or a :class:`PairFailure` saying
    what it raised (an ``Exception`` never escapes: the other pairs go on).

    The pair runs with one BLAS thread per thread of its sweep (``n_jobs`` threads, joblib's
    convention), in this process or on a Dask worker alike, so that the two give the same
    numbers and a worker's thread uses one core.
    """
    notify = notify or (lambda name, stage: None)
    began = perf_counter()
    try:
        # Recording warnings changes the process's warning state: on a worker running several
        # pairs in threads, a warning may be recorded with another pair than its own.
        with (
            threadpool_limits(1, user_api="blas"),
            warnings.catch_warnings(record=True) as caught,
        ):
            notify(pair.name, "reading")
            traverses = pair.load()
            notify(pair.name, "protocol")
            report = paper_protocol(
                traverses.query,
                traverses.reference,
                traverses.ground_truth,
                target_recall=pair.target_recall,
                query_xy=traverses.query_xy,
                reference_xy=traverses.reference_xy,
                name=pair.name,
                n_jobs=n_jobs,
                progress=False,
                **pair.options,
            )
            if traverses.described is not None:
                # The report says how the pair's images were described, as evaluate's does.
                described = f"Images described by {traverses.described}."
                report = replace(report, notes=(described, *report.notes))
            notify(pair.name, "metrics")
            report, text, markdown = report.to_dict(), report.to_text(), report.to_markdown()
    except Exception as error:
        return PairFailure(pair.name, f"{type(error).__name__}: {error}", traceback.format_exc())
    notify(pair.name, "done")
    return PairResult(
        name=pair.name,
        fingerprint=fingerprint,
        seconds=perf_counter() - began,
        report=report,
        text=text,
        markdown=markdown,
        # Each distinct message once: a warning repeated per chunk says nothing more.
        warnings=tuple(dict.fromkeys(str(w.message) for w in caught)),
    )


class ResultFolder:
    """The finished pairs of a benchmark, one folder each under ``out/pairs/``.

    A new pair's folder (``pair.json``, ``report.md``) is written under a temporary name and
    renamed into place, so that it holds a complete result or does not exist; a pair run
    again replaces those two files in its folder, the record last, and leaves whatever else
    is there (a user's notes). The record carries a checksum of itself: a kept result that
    was changed or damaged since is run again, not trusted.
    """

    def __init__(self, out):
        self.folder = Path(out) / PAIRS_FOLDER

    def prepare(self):
        """Refuse a ``pairs`` that is not a folder; remove the pairs a killed run left half
        written (one run at a time per folder)."""
        if self.folder.exists() and not self.folder.is_dir():
            raise ValueError(
                f"out: {self.folder} is not a folder; a benchmark keeps its finished pairs "
                "there: move it, or choose another out"
            )
        for item in self.folder.glob(f".*{_PARTIAL}*"):
            shutil.rmtree(item, ignore_errors=True)

    def finished(self, name, fingerprint):
        """The kept result of pair ``name``, or None: none kept, one of another definition,
        or one changed or damaged since it was written (warned: the pair runs again).

        Raises
        ------
        ValueError
            When the pair's folder is a file: its result could not be kept.
        """
        folder = self.folder / name
        if folder.exists() and not folder.is_dir():
            raise ValueError(
                f"pair {name!r}: {folder} is not a folder; the benchmark keeps the pair's "
                "result there: move it"
            )
        path = folder / RECORD
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            return _damaged(name, path, f"it cannot be read: {error}")
        if not isinstance(record, dict):
            return _damaged(name, path, "it holds no record")
        if record.get("fingerprint") != fingerprint:
            return None  # the pair's definition or files changed: it runs again
        checksum = record.pop("checksum", None)
        if checksum != _checksum(record):
            return _damaged(name, path, "its checksum does not match its content")
        return PairResult.from_dict(record)

    def save(self, result):
        """Keep ``result`` in its pair's folder."""
        record = result.to_dict()
        # The record last: a resumed run trusts the folder by it.
        files = {
            REPORT: result.markdown,
            RECORD: json.dumps({**record, "checksum": _checksum(record)}) + "\n",
        }
        self.folder.mkdir(parents=True, exist_ok=True)
        partial = self.folder / f".{result.name}{_PARTIAL}{os.getpid()}"
        final = self.folder / result.name
        try:
            partial.mkdir()
            for file_name, text in files.items():
                (partial / file_name).write_text(text, encoding="utf-8")
            if not final.exists():
                partial.rename(final)
                return
            # Until the record is replaced, the folder holds the earlier one, of another
            # fingerprint: a resumed run runs the pair again.
            for file_name in files:
                os.replace(partial / file_name, final / file_name)
            partial.rmdir()
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise


# The temporary folder of a pair being saved: ``.<name>.partial-<pid>`` (a pair's name
# cannot start with a dot).
_PARTIAL = ".partial-"


def _checksum(record):
    """A hash of a record's JSON, keys sorted: JSON reads back the floats it wrote."""
    text = json.dumps(record, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _damaged(name, path, problem):
    """Warn that a kept result cannot be trusted; None, as for no result."""
    warnings.warn(
        f"pair {name!r}: the kept result {path} was changed or damaged since the run wrote "
        f"it ({problem}); the pair runs again",
        UserWarning,
        stacklevel=3,
    )
    return None


class _Bars:
    """A progress bar per pair, moved through :data:`STAGES`; never backwards, since a Dask
    worker's news of a stage may arrive after the pair's result."""

    def __init__(self, names, progress):
        width = max(len(name) for name in names)
        self.bars = {
            name: tqdm(
                total=len(STAGES) - 1,
                desc=f"{name:<{width}}",
                position=position,
                disable=None if progress is None else not progress,
                bar_format="{desc} |{bar:20}| {postfix}",
            )
            for position, name in enumerate(names)
        }
        for name in names:
            self.advance(name, "queued")

    def advance(self, name, stage, text=None):
        bar = self.bars[name]
        step = STAGES.index(stage)
        if step >= bar.n:
            bar.n = step
            bar.set_postfix_str(text or stage)

    def event(self, event):
        """A Dask event: ``(timestamp, [name, stage])``."""
        _, (name, stage) = event
        self.advance(name, stage)

    def close(self):
        for bar in self.bars.values():
            bar.close()


class WorkerNotice:
    """Tell the client, from a Dask worker, that a pair reached a stage (an event of
    ``topic``, which the client's progress bars subscribe to)."""

    def __init__(self, topic):
        self.topic = topic

    def __call__(self, name, stage):
        from distributed import get_worker

        get_worker().log_event(self.topic, [name, stage])


def _in_this_process(todo, fingerprints, n_jobs, bars):
    for pair in todo:
        yield run_pair(pair, fingerprints[pair.name], n_jobs=n_jobs, notify=bars.advance)


def _on_dask(client, todo, fingerprints, n_jobs, bars):
    from distributed import as_completed

    topic = f"skvprseq-benchmark-{uuid4().hex}"
    client.subscribe_topic(topic, bars.event)
    futures = {
        client.submit(
            run_pair,
            pair,
            fingerprints[pair.name],
            n_jobs=n_jobs,
            notify=WorkerNotice(topic),
            key=f"{topic}-{pair.name}",
        ): pair.name
        for pair in todo
    }
    try:
        for future in as_completed(futures):
            try:
                outcome = future.result()
            except Exception as error:
                # The task itself could not run: its worker died (memory, a crash).
                outcome = PairFailure(futures[future], f"{type(error).__name__}: {error}")
            future.release()
            yield outcome
    finally:
        client.cancel(list(futures))
        client.unsubscribe_topic(topic)


def _check_client(client):
    if client is not None and not all(hasattr(client, a) for a in ("submit", "subscribe_topic")):
        raise TypeError(
            f"client must be a dask.distributed Client or None, got {type(client).__name__}"
        )


@validate_params(
    {
        "pairs": "no_validation",  # a sequence of BenchmarkPair: checked by check_pairs
        "client": "no_validation",  # a dask.distributed Client: checked by _check_client
        "out": [*PATH, None],
        "n_jobs": N_JOBS,
        "progress": ["boolean", None],
    },
    # The functions a pair runs check their parameters as they do on a Dask worker, where
    # this function's skipping would not reach: both modes refuse alike.
    prefer_skip_nested_validation=False,
)
def paper_benchmark(pairs, *, client=None, out=None, n_jobs=None, progress=None):
    """The paper's protocol on every traverse pair, and the table over them (Table II).

    Every pair is checked first (:meth:`BenchmarkPair.check`), so that a missing file or a
    ground truth that does not fit fails before any work. The pairs then run one after
    another in this process, or, with a Dask ``client``, as one task each on its workers;
    both give the same numbers. A pair that fails is reported in ``failures`` and the
    others go on.

    Parameters
    ----------
    pairs : sequence of BenchmarkPair
        The pairs, of distinct names (e.g. from :func:`load_benchmark_config`).
    client : dask.distributed.Client, optional
        Run the pairs on this client's cluster, one task per pair. Each worker thread runs
        one pair at a time, with one BLAS thread per sweep thread: start workers with
        ``threads_per_worker=1`` (and ``n_jobs=None``) to use a core each.
    out : path, optional
        Keep each finished pair in ``out/pairs/<name>/`` (``pair.json``, ``report.md``)
        as soon as it finishes. A pair already kept there from an earlier call, with the
        same definition and unchanged files, is not run again: an interrupted benchmark
        resumes where it stopped. One run at a time per folder.
    n_jobs : int, optional
        Threads of each pair's sweep (see :func:`sequence_sweep`).
    progress : bool, optional
        A progress bar per pair; by default only on a terminal.

    Returns
    -------
    result : BenchmarkResult

    Examples
    --------
    >>> from skvprseq.evaluation import BenchmarkPair, paper_benchmark
    >>> pairs = [
    ...     BenchmarkPair(f"world {seed}", target_recall=0.7,
    ...                   synthetic={"n_frames": 1200, "n_features": 64, "random_state": seed},
    ...                   options={"param_grid": None, "ablation": False})
    ...     for seed in (0, 1)
    ... ]
    >>> result = paper_benchmark(pairs, progress=False)
    >>> result.names, result.failures
    (['world 0', 'world 1'], ())
    >>> result.methods[:3]
    ['No Seq', 'Ours', 'Fixed (Train Len)']
    """
    pairs = check_pairs(pairs)
    _check_client(client)
    fingerprints = {pair.name: fingerprint(pair) for pair in pairs}
    store = None if out is None else ResultFolder(out)
    results, failures = {}, {}
    if store is not None:
        store.prepare()
        for pair in pairs:
            kept = store.finished(pair.name, fingerprints[pair.name])
            if kept is not None:
                results[pair.name] = kept
    resumed = tuple(results)
    todo = [pair for pair in pairs if pair.name not in results]
    bars = _Bars([pair.name for pair in pairs], progress)
    try:
        for name in resumed:
            bars.advance(name, "done", "kept from an earlier run")
        if client is None:
            outcomes = _in_this_process(todo, fingerprints, n_jobs, bars)
        else:
            outcomes = _on_dask(client, todo, fingerprints, n_jobs, bars)
        for outcome in outcomes:
            if isinstance(outcome, PairFailure):
                failures[outcome.name] = outcome
                bars.advance(outcome.name, "done", f"failed: {outcome.error}"[:60])
                continue
            if store is not None:
                store.save(outcome)
            results[outcome.name] = outcome
            bars.advance(outcome.name, "done", f"done in {outcome.seconds:.0f} s")
    finally:
        bars.close()
    return BenchmarkResult(
        pairs=tuple(results[p.name] for p in pairs if p.name in results),
        failures=tuple(failures[p.name] for p in pairs if p.name in failures),
        resumed=resumed,
    )
