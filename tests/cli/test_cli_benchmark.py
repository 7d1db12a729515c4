"""``skvprseq benchmark``: the table of many pairs on Dask, a folder that keeps finished pairs
for --resume, and bad input refused in one line before any work; the VPR metrics of
``skvprseq sweep``."""

import contextlib
import http.server
import json
import signal
import socket
import socketserver
import threading
import time

import numpy as np
import pytest
from sklearn.linear_model import Ridge
from sklearn.pipeline import Pipeline

from skvprseq import AppearanceVariation, paper_protocol, sequence_sweep, vpr_metrics
from skvprseq.cli import _benchmark, main
from skvprseq.cli._output import MARKER
from skvprseq.datasets import make_traverse_pair
from skvprseq.engine import ground_truth_from_tolerance, make_chunks
from skvprseq.evaluation._benchmark import _run

CONFIG = """
[defaults]
target_recall = 0.7
chunk_size = 30
tune = false
ablation = false
velocities = [1.0]
enhance = "none"
lengths = [1, 3, 5]
{pairs}
"""
WORLD = """
[[pairs]]
name = "{name}"
synthetic = {{ n_frames = 500, n_features = 64, random_state = {seed} }}
"""


def write_config(folder, *worlds, extra=""):
    pairs = "".join(WORLD.format(name=name, seed=seed) for name, seed in worlds)
    path = folder / "benchmark.toml"
    path.write_text(CONFIG.format(pairs=pairs) + extra)
    return path


def run(args, capsys):
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture
def quick_protocol(monkeypatch):
    """The protocol with a ridge model instead of the networks, for the runs in this process;
    returns the names of the pairs it ran, in order."""
    ran = []
    estimator = Pipeline([("variation", AppearanceVariation()), ("regress", Ridge())])

    def protocol(*args, name, **kwargs):
        ran.append(name)
        return paper_protocol(*args, name=name, estimator=estimator, **kwargs)

    monkeypatch.setattr(_run, "paper_protocol", protocol)
    return ran


@pytest.mark.slow
def test_benchmark_on_a_local_cluster_writes_the_table(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    config = write_config(tmp_path, ("world 0", 0), ("world 1", 1))
    out = tmp_path / "out"
    # Dask's default dashboard port held, as by another cluster: the command's cluster takes
    # a free port and says nothing of it.
    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    except OSError:
        pass  # already held by someone else: the same situation
    # One worker: the fan-out itself is tested in tests/evaluation/test_benchmark.py.
    try:
        status, text, err = run(
            ["benchmark", config, "--out", out, "--workers", "1", "--no-progress"], capsys
        )
    finally:
        holder.close()
    assert status == 0, err
    assert "8787" not in err and "warning" not in err
    written = {p.name for p in out.iterdir()}
    assert {"benchmark.json", "benchmark.md", "benchmark.csv", "benchmark.toml"} <= written
    assert {"delta_sects.png", "delta_length.png", "pairs"} <= written and MARKER not in written
    assert sorted(p.name for p in (out / "pairs").iterdir()) == ["world 0", "world 1"]
    table = json.loads((out / "benchmark.json").read_text())
    assert [p["name"] for p in table["pairs"]] == ["world 0", "world 1"]
    kept = json.loads((out / "pairs" / "world 0" / "pair.json").read_text())
    assert kept["report"]["rows"] == table["pairs"][0]["rows"]
    assert "world 0 (70 %)" in text and "VPR metrics on the test chunks" in text
    assert (out / "benchmark.md").read_text().startswith("# Benchmark")


def test_an_interrupted_benchmark_keeps_its_finished_pairs_and_resumes(
    tmp_path, capsys, quick_protocol, monkeypatch
):
    config = write_config(tmp_path, ("a", 0), ("b", 1), ("c", 2))
    out = tmp_path / "out"
    args = ["benchmark", config, "--out", out, "--workers", "0", "--no-progress"]
    complete = tmp_path / "complete"
    status, _, err = run([*args[:3], complete, *args[4:]], capsys)
    assert status == 0, err

    quick = _run.paper_protocol

    def interrupted_on_b(*positional, name, **kwargs):
        if name == "b":
            raise KeyboardInterrupt
        return quick(*positional, name=name, **kwargs)

    monkeypatch.setattr(_run, "paper_protocol", interrupted_on_b)
    status, _, err = run(args, capsys)
    assert status == 130
    assert f"interrupted; finished pairs kept: run it again with --resume --out {out}" in err
    assert {p.name for p in out.iterdir()} == {"pairs"}
    assert [p.name for p in (out / "pairs").iterdir()] == ["a"]

    monkeypatch.setattr(_run, "paper_protocol", quick)
    quick_protocol.clear()
    status, text, err = run([*args, "--resume"], capsys)
    assert status == 0, err
    assert quick_protocol == ["b", "c"]
    assert "(3 pairs, 1 of them kept from the earlier run)" in text
    resumed = json.loads((out / "benchmark.json").read_text())
    expected = json.loads((complete / "benchmark.json").read_text())
    assert resumed["pairs"] == [
        {**pair, "seconds": got["seconds"]}
        for pair, got in zip(expected["pairs"], resumed["pairs"])
    ]
    assert resumed["resumed"] == ["a"]


def test_a_failing_pair_is_one_line_and_the_others_are_written(tmp_path, capsys, quick_protocol):
    config = write_config(
        tmp_path,
        ("good", 0),
        extra='\n[[pairs]]\nname = "bad"\nsynthetic = { n_frames = 45, n_features = 64 }\n',
    )
    out = tmp_path / "out"
    status, text, err = run(
        ["benchmark", config, "--out", out, "--workers", "0", "--no-progress"], capsys
    )
    assert status == 1
    assert "pair 'bad' failed: ValueError: 4 chunks are too few for the train" in err
    assert f"1 of 2 pairs failed; fix them and run again with --resume --out {out}" in err
    assert [p.name for p in (out / "pairs").iterdir()] == ["good"]
    assert "- bad: ValueError" in (out / "benchmark.md").read_text()
    assert "good (70 %)" in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('\n[[pairs]]\nname = "a"\nsynthetic = {}\n', "pair 'a', name: two pairs have this name"),
        ("\nspeed = 3\n", "pair 'a', speed: unknown key"),
        ('\n[[pairs]]\nname = "x"\nquery = "none.npy"\n', "pair 'x', query: no file or folder"),
    ],
)
def test_a_bad_config_is_one_line_before_any_work(tmp_path, capsys, extra, message):
    config = write_config(tmp_path, ("a", 0), extra=extra)
    out = tmp_path / "out"
    status, _, err = run(["benchmark", config, "--out", out], capsys)
    assert status == 1
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not out.exists()


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(_benchmark, "CONNECT_TIMEOUT", "1s")
    config = write_config(tmp_path, ("a", 0))
    out = tmp_path / "out"
    status, _, err = run(
        ["benchmark", config, "--out", out, "--scheduler", "tcp://127.0.0.1:9"], capsys
    )
    assert status == 1
    (line,) = err.strip().splitlines()
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in line
    assert not out.exists()


class _Quiet(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args):
        pass  # not into the command's captured stderr


class _Garbage(socketserver.BaseRequestHandler):
    def handle(self):
        self.request.sendall(b"\xff" * 64)  # a frame "length" of 2**64 - 1 bytes
        self.request.recv(1 << 16)


class _Hangs(socketserver.BaseRequestHandler):
    def handle(self):
        self.request.recv(1 << 16)
        time.sleep(30)  # reads what Dask sends, and says nothing


@contextlib.contextmanager
def serving(handler):
    """A TCP server of ``handler`` on a free local port, in a thread: its address."""
    server_type = http.server.ThreadingHTTPServer if handler is _Quiet else None
    server = (server_type or socketserver.ThreadingTCPServer)(("127.0.0.1", 0), handler)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


@contextlib.contextmanager
def returns_within(seconds):
    """Fail, rather than hang, when the block does not finish within ``seconds``."""

    def stop(signum, frame):
        raise AssertionError(f"did not return within {seconds} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.parametrize(
    ("handler", "why"),
    [
        (_Quiet, "gave no Dask handshake within 0.5 s"),  # a web server: a dashboard's port
        (_Hangs, "gave no Dask handshake within 0.5 s"),
        (_Garbage, "answered in no Dask protocol (ValueError"),
    ],
)
def test_a_service_that_is_not_a_dask_scheduler_is_one_line_at_once(
    tmp_path, capsys, monkeypatch, handler, why
):
    distributed = pytest.importorskip("distributed")
    from packaging.version import Version

    monkeypatch.setattr(_benchmark, "CONNECT_TIMEOUT", "0.5s")
    config = write_config(tmp_path, ("a", 0))
    out = tmp_path / "out"
    with serving(handler) as address, returns_within(20):
        began = time.perf_counter()
        status, _, err = run(["benchmark", config, "--out", out, "--scheduler", address], capsys)
        elapsed = time.perf_counter() - began
    assert status == 1
    (line,) = err.strip().splitlines()
    reasons = {why}
    if Version(distributed.__version__) < Version("2024.1"):
        # Older releases (the oldest pyproject.toml allows, 2023.1) time out inside their
        # own handshake, garbage or not.
        reasons.add("gave no Dask handshake within 0.5 s")
    assert any(
        f"cannot reach the Dask scheduler at {address}: what listens there {reason}" in line
        for reason in reasons
    ), line
    assert "the scheduler's port, 8786 by default" in line
    assert elapsed < 5  # the connection's bound, then the handshake's: 1 s here
    assert not out.exists()


def test_a_scheduler_is_told_from_a_worker():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        # Its web server on a free port: the default, 8787, warns when another run has it.
        dashboard_address=":0",
    ) as cluster:
        _benchmark.check_scheduler(cluster.scheduler_address)  # no error
        (worker,) = [w.address for w in cluster.workers.values()]
        with pytest.raises(_benchmark.CommandError) as error:
            _benchmark.check_scheduler(worker)
    assert str(error.value) == (
        f"cannot reach the Dask scheduler at {worker}: what listens there is a Dask Worker, "
        "not a scheduler; give the scheduler's address (the one its workers were started with)"
    )


def test_the_folder_rules(tmp_path, capsys):
    config = write_config(tmp_path, ("a", 0))
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "mine.txt").write_text("keep")
    cases = [
        (["--out", taken], "already exists and is not empty; give --resume to continue"),
        (["--resume"], "--resume needs --out DIR"),
        (["--out", taken, "--resume"], "holds no benchmark run (no pairs/ folder)"),
        (["--workers", "1", "--scheduler", "tcp://x:1"], "give --workers (a local cluster)"),
    ]
    for extra, message in cases:
        status, _, err = run(["benchmark", config, *extra], capsys)
        assert status == 1 and message in err, err
    assert (taken / "mine.txt").read_text() == "keep" and len(list(taken.iterdir())) == 1
    busy = tmp_path / "busy"
    (busy / "pairs").mkdir(parents=True)
    (busy / MARKER).write_text(f"1\n{socket.gethostname()}\n")
    status, _, err = run(["benchmark", config, "--out", busy, "--resume"], capsys)
    assert status == 1 and "is in use: another run (process 1)" in err


def test_sweep_prints_and_writes_the_vpr_metrics(tmp_path, capsys):
    pair = make_traverse_pair(n_frames=400, n_features=64, random_state=2)
    np.save(tmp_path / "query.npy", pair.query)
    np.save(tmp_path / "reference.npy", pair.reference)
    out = tmp_path / "sweep"
    args = [
        "sweep",
        "--query",
        tmp_path / "query.npy",
        "--reference",
        tmp_path / "reference.npy",
        "--tolerance",
        "2",
        "--chunk-size",
        "40",
        "--lengths",
        "1,5",
        "--out",
        out,
        "--no-progress",
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    chunks = make_chunks(400, size=40, step=5)
    sweep = sequence_sweep(
        pair.query,
        pair.reference,
        ground_truth_from_tolerance(400),
        chunks,
        lengths=[1, 5],
        per_query=True,
        progress=False,
    )
    expected = vpr_metrics(sweep)
    assert json.loads((out / "vpr_metrics.json").read_text()) == expected.to_dict()
    assert "\n".join(expected.table()) in text
    assert (out / "precision_recall.png").is_file()
