"""The benchmark's TOML files, fuzzed: every option a pair takes, given values of the wrong type
or out of range, is refused before any work, naming the pair and the key, alike in this
process and on Dask; the values the contract accepts load as written.

Each option has a strategy of values the contract accepts and a predicate of the values it
certainly refuses (for the traverses of :data:`N_FRAMES` frames and chunks of :data:`CHUNK`);
the refused values are drawn from every TOML type (integers, floats with NaN and infinities,
strings, booleans, arrays, tables), filtered by that predicate, and from the edges of each
range.
"""

import itertools
import math
import string
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skvprseq.cli import main
from skvprseq.evaluation import load_benchmark_config, paper_benchmark
from skvprseq.evaluation._benchmark import _config, _run

N_FRAMES = 300  # each synthetic traverse of the file
CHUNK = 50  # the file's default chunk_size
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEW = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def toml(value):
    """``value`` written as a TOML value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml(item) for item in value) + "]"
    return "{ " + ", ".join(f"{key} = {toml(item)}" for key, item in value.items()) + " }"


def document(key, value, where):
    """Two pairs, "first" and "second"; ``key = value`` in the defaults (both pairs take it)
    or in the second pair alone. Returns the text and the pair the error must name."""
    defaults = {"target_recall": 0.7, "chunk_size": CHUNK}
    second = {"name": "second", "synthetic": {"n_frames": N_FRAMES, "n_features": 64}}
    (defaults if where == "defaults" else second)[key] = value
    first = {"name": "first", "synthetic": {"n_frames": N_FRAMES, "n_features": 64}}
    lines = ["[defaults]", *(f"{k} = {toml(v)}" for k, v in defaults.items())]
    for table in (first, second):
        lines += ["", "[[pairs]]", *(f"{k} = {toml(v)}" for k, v in table.items())]
    return "\n".join(lines) + "\n", "first" if where == "defaults" else "second"


def is_int(value):
    return isinstance(value, int) and not isinstance(value, bool)


def is_real(value):
    return (is_int(value) or isinstance(value, float)) and not (
        isinstance(value, float) and math.isnan(value)
    )


def is_positive_finite(value):
    return is_real(value) and 0 < value < math.inf


def certainly_refused_lengths(value):
    if not isinstance(value, list):
        return not (is_int(value) and value == 1)  # one length: it must be 1
    if not value or not all(is_real(v) and math.isfinite(v) and v == int(v) for v in value):
        return True
    lengths = [int(v) for v in value]
    increasing = all(a < b for a, b in itertools.pairwise(lengths))
    return lengths[0] != 1 or not increasing or lengths[-1] > 2 * N_FRAMES


def certainly_refused_velocities(value):
    if value == "auto":
        return False
    values = value if isinstance(value, list) else [value]
    positive = all(is_positive_finite(v) for v in values)
    return not values or not positive or len(set(values)) < len(values)


def certainly_refused_fractions(value):
    if not isinstance(value, list) or len(value) != 3:
        return True
    if not all(is_real(v) and 0 <= v <= 1 for v in value):
        return True
    return abs(sum(value) - 1) > 1e-6  # within the check's 1e-9, or clearly off


def choice(*values):
    return st.sampled_from(values)


scalars = st.one_of(
    st.integers(-(2**63), 2**63 - 1),
    st.integers(-3, 3),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(string.ascii_letters + string.digits + " -_.,", max_size=12),
    choice("auto", "none", "centered", "trailing", "linear", "cosine", "0.5", "1"),
    st.booleans(),
)
anything = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.dictionaries(choice("a", "n", "value"), scalars, max_size=2),
)
fractions = st.tuples(st.floats(0, 0.5), st.floats(0, 0.5)).map(lambda ab: [*ab, 1 - sum(ab)])

# Per option: (values accepted, values certainly refused, values at the edges of its range).
OPTIONS = {
    "ablation": (st.booleans(), lambda v: not isinstance(v, bool), choice(0, 1, "no", "false")),
    "tune": (st.booleans(), lambda v: not isinstance(v, bool), choice(0, 1, "yes", "true")),
    "coverage": (
        st.floats(0, 1, exclude_min=True),
        lambda v: not (is_real(v) and 0 < v <= 1),
        choice(-0.5, 0, 0.0, -0.0, 1.5, 1.0000001, math.nan, math.inf, "0.5", True),
    ),
    "alignment": (
        choice("centered", "trailing"),
        lambda v: v not in ("centered", "trailing"),
        choice("sideways", "centred", "Centered", "", 0),
    ),
    "exclusion": (
        st.integers(0, 1000),
        lambda v: not (is_int(v) and v >= 0),
        choice(-3, -1, 1.5, 2.0, "2", True, math.nan),
    ),
    "step": (
        st.integers(1, 100),
        lambda v: not (is_int(v) and v >= 1),
        choice(0, -1, 7.5, 1.0, "1", True, math.inf),
    ),
    "ref_scale": (
        st.floats(0.5, 1.0),
        # Windows of CHUNK * ref_scale frames must round to one frame and fit the reference.
        lambda v: not (is_positive_finite(v) and 0.02 <= v <= N_FRAMES / CHUNK),
        choice(0, 0.0, -1.0, "2", math.inf, math.nan, 1e-300, 1e300, 7.0, True),
    ),
    "enhance": (
        st.one_of(choice("auto", "none"), st.integers(1, N_FRAMES - 1)),
        lambda v: not (v in ("auto", "none") or (is_int(v) and 1 <= v < N_FRAMES)),
        choice(0, -1, 2.5, 10.0, N_FRAMES, 10**9, "10", "off", True),
    ),
    "velocities": (
        st.one_of(
            st.just("auto"),
            st.floats(0.1, 10),
            st.lists(st.floats(0.1, 10), min_size=1, max_size=4, unique=True),
        ),
        certainly_refused_velocities,
        choice([0, 1], [0.0], [-1.0, 1.0], [], [math.inf], [math.nan], "1", [True], [1, 1.0], 0.0),
    ),
    "lengths": (
        st.lists(st.integers(2, 2 * N_FRAMES), max_size=5, unique=True).map(
            lambda rest: [1, *sorted(rest)]
        ),
        certainly_refused_lengths,
        choice(
            [1, 2.5],
            [True, 3],
            [3, 5],
            [1, 1],
            [1, 3, 2],
            [],
            [0, 1],
            [1, 2 * N_FRAMES + 1],
            [1, 1e300],
            [1.0, 1e19],
            [1, "3"],
            "1,3",
            3,
            1.0,
            [[1, 3]],
        ),
    ),
    "chunk_size": (
        st.integers(1, N_FRAMES),
        lambda v: not (is_int(v) and 1 <= v <= N_FRAMES),
        choice("50", 0, -5, 50.0, 12.5, N_FRAMES + 1, 10**12, True),
    ),
    "metric": (
        choice("cosine", "euclidean"),
        lambda v: v not in ("cosine", "euclidean"),
        choice("Cosine", "l2", "", 1),
    ),
    "windows": (
        choice("linear", "ground-truth"),
        # "positions" needs the position files, which these pairs lack.
        lambda v: v not in ("linear", "ground-truth"),
        choice("positions", "ground_truth", "gt", 0),
    ),
    "random_state": (
        st.integers(0, 2**32 - 1),
        lambda v: not (is_int(v) and 0 <= v < 2**32),
        choice(-1, 2**32, 1.5, 0.0, "0", True, False),
    ),
    "fractions": (
        fractions,
        certainly_refused_fractions,
        choice([0.3, 0.2], [0.5, 0.5, 0.5], [-0.1, 0.6, 0.5], [0.3, 0.2, "0.5"], 0.3, [True, 0, 0]),
    ),
}


def test_every_option_of_a_file_is_fuzzed():
    assert set(OPTIONS) == _config._OPTION_KEYS


@st.composite
def refused(draw, keys=None):
    key = draw(st.sampled_from(sorted(keys or OPTIONS)))
    _, certainly_refused, edges = OPTIONS[key]
    value = draw(st.one_of(edges, anything.filter(certainly_refused)))
    return key, value, draw(choice("defaults", "pair"))


@st.composite
def accepted(draw):
    key = draw(st.sampled_from(sorted(OPTIONS)))
    return key, draw(OPTIONS[key][0]), draw(choice("defaults", "pair"))


def written(text):
    folder = Path(tempfile.mkdtemp())
    path = folder / "benchmark.toml"
    path.write_text(text, encoding="utf-8")
    return path


def assert_names(error, pair, key):
    assert isinstance(error, (TypeError, ValueError)), error
    message = str(error)
    assert message.startswith(f"pair {pair!r}, "), message
    assert key in message.split(":")[0], message  # the key, before the reason


@pytest.mark.slow
@FUZZ
@given(refused())
def test_a_wrong_value_is_refused_naming_the_pair_and_the_key(case):
    key, value, where = case
    text, pair = document(key, value, where)
    with pytest.raises((TypeError, ValueError)) as error:
        load_benchmark_config(written(text))
    assert_names(error.value, pair, key)


@FUZZ
@given(accepted())
def test_a_right_value_loads_as_written(case):
    key, value, where = case
    text, _ = document(key, value, where)
    pairs = load_benchmark_config(written(text))
    taking = pairs if where == "defaults" else pairs[1:]
    # TOML has no null ("none") and no tuple (the arrays of velocities and fractions).
    expected = None if key == "enhance" and value == "none" else value
    if key in ("velocities", "fractions") and isinstance(value, list):
        expected = tuple(value)
    for pair in taking:
        if key == "tune":
            assert pair.options.get("param_grid", "tuned") == ("tuned" if value else None)
        else:
            assert pair.options[key] == expected
    if where == "pair" and key not in ("chunk_size", "tune"):
        assert key not in pairs[0].options


@pytest.fixture(scope="module")
def cluster():
    """A Dask cluster in this process: its scheduler's tasks can be counted."""
    distributed = pytest.importorskip("dask.distributed")
    with (
        distributed.LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=False,
            # Its web server on a free port: the default, 8787, warns when another run has it.
            dashboard_address=":0",
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield cluster, client


def unchecked_pairs(text, folder):
    """The pairs of a file as :func:`load_benchmark_config` builds them, before its checks."""
    document = tomllib.loads(text)
    defaults = document.get("defaults", {})
    return [
        _config._pair(index, table, defaults, folder)
        for index, table in enumerate(document["pairs"])
    ]


@FEW
@given(refused(keys=set(OPTIONS) - {"tune"}))  # tune is the file's, not a pair's
def test_both_modes_refuse_alike_before_any_work(cluster, case):
    dask_cluster, client = cluster
    key, value, where = case
    text, pair = document(key, value, where)
    with pytest.raises((TypeError, ValueError)) as loaded:
        load_benchmark_config(written(text))
    assert_names(loaded.value, pair, key)
    folder = Path(tempfile.mkdtemp())
    pairs = unchecked_pairs(text, folder)
    ran = []
    original = _run.run_pair
    _run.run_pair = lambda *args, **kwargs: ran.append(args)  # a pair run would be seen
    try:
        for mode in (None, client):
            with pytest.raises(type(loaded.value)) as error:
                paper_benchmark(pairs, client=mode, out=folder / "out", progress=False)
            assert str(error.value) == str(loaded.value)
    finally:
        _run.run_pair = original
    assert ran == [] and not (folder / "out").exists()
    assert not dask_cluster.scheduler.tasks  # nothing was sent to the workers


@pytest.mark.parametrize("workers", ["0", "1"])
@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("ablation", "no"),
        ("coverage", -0.5),
        ("alignment", "sideways"),
        ("exclusion", -3),
        ("step", 0),
        ("ref_scale", "2"),
        ("enhance", 0),
        ("velocities", [0, 1]),
        ("lengths", [1, 2.5]),
        ("chunk_size", "50"),
    ],
)
def test_the_command_refuses_in_one_line_before_a_worker_starts(
    tmp_path, capsys, monkeypatch, workers, key, value
):
    from skvprseq.cli import _benchmark

    started = []
    monkeypatch.setattr(_benchmark, "dask_client", lambda *args: started.append(args))
    text, pair = document(key, value, "pair")
    config = tmp_path / "benchmark.toml"
    config.write_text(text)
    status = main(["benchmark", str(config), "--out", str(tmp_path / "out"), "--workers", workers])
    err = capsys.readouterr().err
    assert status == 1
    (line,) = err.strip().splitlines()
    assert line.startswith(f"skvprseq benchmark: error: pair {pair!r}, {key}"), line
    assert started == [] and not (tmp_path / "out").exists()


def test_the_longest_length_of_a_pair_is_the_sweeps():
    from skvprseq import make_chunks, sequence_sweep
    from skvprseq.datasets import make_traverse_pair
    from skvprseq.evaluation import BenchmarkPair

    world = {"n_frames": N_FRAMES, "n_features": 64, "random_state": 0}
    traverses = make_traverse_pair(**world)
    chunks = make_chunks(N_FRAMES, size=CHUNK)
    longest = 2 * N_FRAMES
    BenchmarkPair("p", 0.7, synthetic=world, options={"lengths": [1, longest]}).check()
    sweep = sequence_sweep(
        traverses.query, traverses.reference, traverses.ground_truth, chunks, lengths=[1, longest]
    )
    assert sweep.lengths.tolist() == [1, longest]
    too_long = BenchmarkPair("p", 0.7, synthetic=world, options={"lengths": [1, longest + 1]})
    with pytest.raises(
        ValueError, match=f"pair 'p', lengths: lengths must be at most .* {longest}"
    ):
        too_long.check()
    with pytest.raises(
        ValueError, match=f"lengths must be at most n_query \\+ n_reference = {longest}"
    ):
        sequence_sweep(
            traverses.query,
            traverses.reference,
            traverses.ground_truth,
            chunks,
            lengths=[1, longest + 1],
        )


@pytest.mark.parametrize(
    ("world", "message"),
    [
        ("{ n_frames = 300, n_features = 16 }", "synthetic.n_features: must be an int in the"),
        ('{ n_frames = 300, difficulty = "brutal" }', "synthetic.difficulty: must be a str among"),
        ('{ n_frames = "300" }', "synthetic.n_frames: must be an int in the range [2, inf)"),
    ],
)
def test_a_synthetic_world_is_checked_before_any_work(world, message):
    text = f'[[pairs]]\nname = "w"\ntarget_recall = 0.7\nchunk_size = 50\nsynthetic = {world}\n'
    with pytest.raises(ValueError) as error:
        load_benchmark_config(written(text))
    assert str(error.value).startswith(f"pair 'w', {message}")
