"""The benchmark over many pairs: checks before any work, the same numbers as the protocol run
by hand, on Dask as in this process, failures kept apart, and the resume of an interrupted
run."""

import json
import re

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from skvprseq import ground_truth_from_tolerance, paper_protocol
from skvprseq.datasets import PatchNormalizedThumbnail, load_image_folder, make_traverse_pair
from skvprseq.evaluation import (
    BenchmarkPair,
    BenchmarkResult,
    load_benchmark_config,
    paper_benchmark,
)
from skvprseq.evaluation._benchmark import _run

# Quick protocol settings: a ridge model instead of the networks, straight sequences.
QUICK = {
    "chunk_size": 30,
    "param_grid": None,
    "ablation": False,
    "velocities": (1.0,),
    "enhance": None,
}


@pytest.fixture(scope="module")
def quick(ridge_pipeline):
    return {**QUICK, "estimator": ridge_pipeline()}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A synthetic pair saved as descriptor files, its pairs ground truth and positions."""
    folder = tmp_path_factory.mktemp("files")
    pair = make_traverse_pair(n_frames=600, n_features=64, random_state=4)
    np.save(folder / "query.npy", pair.query)
    np.save(folder / "reference.npy", pair.reference)
    rows, cols = pair.ground_truth.nonzero()
    np.save(folder / "truth.npy", np.c_[rows, cols])
    np.save(folder / "short_truth.npy", np.c_[rows, cols][rows < 300] + [0, 400])
    xy = np.c_[np.arange(600.0), np.zeros(600)]
    np.savetxt(folder / "xy.csv", xy, delimiter=",", header="x,y", comments="")
    np.savetxt(folder / "short_xy.csv", xy[:500], delimiter=",", header="x,y", comments="")
    return folder, pair


def synthetic(name, seed, options, **kwargs):
    world = {"n_frames": 600, "n_features": 64, "random_state": seed}
    return BenchmarkPair(name, 0.7, synthetic=world, options=options, **kwargs)


def test_each_pair_gives_the_protocol_run_by_hand(files, quick):
    folder, pair = files
    pairs = [
        BenchmarkPair(
            "files",
            0.7,
            query=folder / "query.npy",
            reference=folder / "reference.npy",
            ground_truth=folder / "truth.npy",
            options=quick,
        ),
        synthetic("world", 5, quick),
    ]
    result = paper_benchmark(pairs, progress=False)
    assert result.names == ["files", "world"] and result.failures == ()
    # A pair runs with one BLAS thread (run_pair): so does the run by hand, whose float32
    # products would otherwise round by another blocking (seen with the oldest numpy).
    with threadpool_limits(1, user_api="blas"):
        by_hand = paper_protocol(
            pair.query,
            pair.reference,
            pair.ground_truth,
            target_recall=0.7,
            name="files",
            progress=False,
            **quick,
        )
    assert result["files"].report == json.loads(json.dumps(by_hand.to_dict()))
    assert result["files"].text == by_hand.to_text()
    # Table II: a row per pair, the methods in the paper's order, each cell from its row.
    assert result.methods[:5] == [
        "No Seq",
        "Ours",
        "Fixed (Train Len)",
        "Fixed (Match Len)",
        "Fixed (Match Sects)",
    ]
    ours = by_hand.row("Ours")
    (line,) = [line for line in str(result).splitlines() if line.startswith("files (70 %)")]
    cells = re.split(r"\s{2,}", line)
    assert cells[2] == f"{ours.sects:.1f} % at {ours.median_length:g}"
    sects_delta = ours.sects - by_hand.row("Fixed (Match Len)").sects
    assert result.deltas()["sects"][0] == pytest.approx(sects_delta)
    match_sects = by_hand.row("Fixed (Match Sects)").median_length
    length_delta = match_sects - ours.median_length
    assert result.deltas()["length"][0] == pytest.approx(length_delta, nan_ok=True)


def test_the_table_renders_as_markdown_csv_and_json(quick, tmp_path):
    result = paper_benchmark([synthetic("a", 0, quick), synthetic("b", 1, quick)], progress=False)
    markdown = result.to_markdown()
    assert "| Pair (target) | No Seq | Ours | Fixed (Train Len) |" in markdown
    assert markdown.count("| a (70 %) |") == 1 and "| Pair | Len | R@1 | R@5 |" in markdown
    lines = result.to_csv(tmp_path / "table.csv").splitlines()
    assert (
        lines[0] == "pair,target_recall,method,sects,median_length,mean_length,margin,mean_margin"
    )
    assert (tmp_path / "table.csv").read_text().splitlines() == lines
    ours = [line.split(",") for line in lines[1:] if line.split(",")[2] == "Ours"]
    assert [row[0] for row in ours] == ["a", "b"]
    assert float(ours[0][3]) == pytest.approx(result["a"].row("Ours")["sects"])
    loaded = json.loads(result.to_json(tmp_path / "table.json"))
    assert [p["name"] for p in loaded["pairs"]] == ["a", "b"]
    assert loaded["pairs"][0]["rows"] == result["a"].report["rows"]
    assert loaded["deltas"]["sects"] == pytest.approx(result.deltas()["sects"])
    with pytest.raises(KeyError, match=r"no finished pair named 'c'; pairs are \['a', 'b'\]"):
        result["c"]


@pytest.mark.slow
def test_on_dask_the_results_are_the_sequential_ones(quick, monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    pairs = [synthetic(f"world {seed}", seed, quick) for seed in (0, 1, 2)]
    sequential = paper_benchmark(pairs, progress=False)
    events = []
    monkeypatch.setattr(_run._Bars, "event", lambda bars, event: events.append(event[1]))
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        on_dask = paper_benchmark(pairs, client=client, progress=False)
    assert on_dask.names == sequential.names
    for mine, theirs in zip(on_dask.pairs, sequential.pairs):
        assert mine.report == theirs.report
        assert mine.fingerprint == theirs.fingerprint
    # The pairs differ, so the comparison is not between equal tables.
    assert len({p.row("Ours")["sects"] for p in sequential.pairs}) > 1
    # The workers told the client's progress bars where each pair was.
    assert sorted(name for name, stage in events if stage == "protocol") == on_dask.names


def test_a_failing_pair_is_reported_and_the_others_finish(quick, tmp_path):
    # Too short a route for the split: known only once its chunks are cut.
    broken = BenchmarkPair("broken", 0.7, synthetic={"n_frames": 45}, options=quick)
    result = paper_benchmark([synthetic("good", 0, quick), broken], out=tmp_path, progress=False)
    assert result.names == ["good"]
    (failure,) = result.failures
    assert failure.name == "broken" and "4 chunks are too few" in failure.error
    assert "Traceback" in failure.traceback
    assert (tmp_path / "pairs" / "good" / "pair.json").is_file()
    assert not (tmp_path / "pairs" / "broken").exists()
    assert "- broken: ValueError: 4 chunks are too few for the train" in str(result)


def test_an_interrupted_run_resumes_where_it_stopped(quick, tmp_path, monkeypatch):
    pairs = [synthetic(name, seed, quick) for seed, name in enumerate(("a", "b", "c"))]
    complete = paper_benchmark(pairs, progress=False)
    ran, interrupt = [], {"b"}

    def protocol(*args, name, **kwargs):
        ran.append(name)
        if name in interrupt:
            raise KeyboardInterrupt
        return paper_protocol(*args, name=name, **kwargs)

    monkeypatch.setattr(_run, "paper_protocol", protocol)
    with pytest.raises(KeyboardInterrupt):
        paper_benchmark(pairs, out=tmp_path, progress=False)
    assert ran == ["a", "b"]
    assert sorted(p.name for p in (tmp_path / "pairs").iterdir()) == ["a"]

    ran.clear()
    interrupt.clear()
    resumed = paper_benchmark(pairs, out=tmp_path, progress=False)
    assert ran == ["b", "c"] and resumed.resumed == ("a",)
    assert [p.report for p in resumed.pairs] == [p.report for p in complete.pairs]
    # A pair whose definition changed is run again; the others are kept.
    ran.clear()
    changed = [*pairs[:2], synthetic("c", 2, {**quick, "chunk_size": 40})]
    again = paper_benchmark(changed, out=tmp_path, progress=False)
    assert ran == ["c"] and again.resumed == ("a", "b")
    assert again["c"].report["test_chunks"] != complete["c"].report["test_chunks"]


def test_a_pair_run_again_keeps_the_files_it_did_not_write(quick, tmp_path):
    paper_benchmark([synthetic("a", 0, quick)], out=tmp_path, progress=False)
    folder = tmp_path / "pairs" / "a"
    (folder / "notes.txt").write_text("mine")
    first = json.loads((folder / "pair.json").read_text())
    # Its definition changed: the pair runs again, into the same folder.
    changed = synthetic("a", 0, {**quick, "chunk_size": 40})
    again = paper_benchmark([changed], out=tmp_path, progress=False)
    assert again.resumed == ()
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt", "pair.json", "report.md"]
    assert (folder / "notes.txt").read_text() == "mine"
    record = json.loads((folder / "pair.json").read_text())
    assert record["fingerprint"] != first["fingerprint"]
    assert (folder / "report.md").read_text() == again["a"].markdown
    # A folder without pair.json (a user's, or a record deleted): the pair runs into it.
    (folder / "pair.json").unlink()
    paper_benchmark([changed], out=tmp_path, progress=False)
    assert (folder / "notes.txt").read_text() == "mine" and (folder / "pair.json").is_file()
    assert sorted(p.name for p in (tmp_path / "pairs").iterdir()) == ["a"]  # no leftovers


@pytest.mark.parametrize(
    ("damage", "problem"),
    [
        (lambda record: {**record, "report": {}}, "its checksum does not match its content"),
        (lambda record: {**record, "name": "renamed"}, "its checksum does not match"),
        (lambda record: [record], "it holds no record"),
        (None, "it cannot be read"),
    ],
)
def test_a_kept_result_changed_since_is_run_again(quick, tmp_path, damage, problem):
    pairs = [synthetic("a", 0, quick), synthetic("b", 1, quick)]
    complete = paper_benchmark(pairs, out=tmp_path, progress=False)
    path = tmp_path / "pairs" / "a" / "pair.json"
    record = json.loads(path.read_text())
    path.write_text("{not json" if damage is None else json.dumps(damage(record)))
    with pytest.warns(UserWarning) as warned:
        resumed = paper_benchmark(pairs, out=tmp_path, progress=False)
    (warning,) = [w for w in warned if "kept result" in str(w.message)]
    assert str(warning.message).startswith(f"pair 'a': the kept result {path} was changed")
    assert problem in str(warning.message) and "the pair runs again" in str(warning.message)
    assert resumed.resumed == ("b",) and resumed.names == ["a", "b"]
    assert resumed["a"].report == complete["a"].report
    # Written again, it is trusted again.
    assert paper_benchmark(pairs, out=tmp_path, progress=False).resumed == ("a", "b")


def test_names_that_differ_only_in_case_are_refused(quick):
    with pytest.raises(ValueError) as error:
        paper_benchmark([synthetic("Winter", 0, quick), synthetic("winter", 1, quick)])
    assert str(error.value).startswith(
        "pair 'winter', name: pair 'Winter' differs only in case, and their output folders "
        "would be one on a case-insensitive file system"
    )


def test_stretches_cut_the_traverses_the_ground_truth_and_the_positions(files):
    folder, pair = files
    stretch = BenchmarkPair(
        "stretch",
        0.7,
        query=folder / "query.npy",
        reference=folder / "reference.npy",
        ground_truth=folder / "truth.npy",
        query_positions=folder / "xy.csv",
        reference_positions=folder / "xy.csv",
        query_frames=(100, 400),
        reference_frames=(50, 450),
        options=QUICK,
    )
    stretch.check()
    loaded = stretch.load()
    np.testing.assert_array_equal(loaded.query, pair.query[100:400])
    np.testing.assert_array_equal(loaded.reference, pair.reference[50:450])
    dense = pair.ground_truth.toarray()[100:400, 50:450]
    np.testing.assert_array_equal(loaded.ground_truth.toarray(), dense)
    np.testing.assert_array_equal(loaded.query_xy[:, 0], np.arange(100.0, 400.0))
    tolerance = BenchmarkPair(
        "aligned",
        0.7,
        query=pair.query,
        reference=pair.reference,
        tolerance=2,
        query_frames=(0, 300),
        reference_frames=(0, 300),
    )
    expected = ground_truth_from_tolerance(300, 300, tolerance=2).toarray()
    np.testing.assert_array_equal(tolerance.load().ground_truth.toarray(), expected)


def test_a_config_file_gives_the_pairs_it_describes(files, tmp_path):
    folder, _ = files
    config = tmp_path / "benchmark.toml"
    config.write_text(
        f"""
[defaults]
target_recall = 0.7
chunk_size = 40
tune = false

[[pairs]]
name = "files"
query = "{folder / "query.npy"}"
reference = "{folder / "reference.npy"}"
ground_truth = "{folder / "truth.npy"}"
enhance = "none"
velocities = [1.0, 1.25]

[[pairs]]
name = "relative"
query = "data/query.npy"
reference = "data/query.npy"
tolerance = 1
target_recall = 0.5
query_frames = [0, 200]
"""
    )
    (tmp_path / "data").mkdir()
    np.save(tmp_path / "data" / "query.npy", np.ones((300, 4), dtype=np.float32))
    first, second = load_benchmark_config(config)
    assert first.name == "files" and first.target_recall == 0.7
    assert first.ground_truth == folder / "truth.npy"
    assert dict(first.options) == {
        "chunk_size": 40,
        "param_grid": None,
        "enhance": None,
        "velocities": (1.0, 1.25),
    }
    assert second.query == tmp_path / "data" / "query.npy" and second.target_recall == 0.5
    assert second.query_frames == (0, 200)


PAIR = """
[[pairs]]
name = "a"
target_recall = 0.7
query = "{folder}/query.npy"
reference = "{folder}/reference.npy"
ground_truth = "{folder}/truth.npy"
"""


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (PAIR + "colour = 'red'\n", r"pair 'a', colour: unknown key"),
        (PAIR.replace("query.npy", "nowhere.npy"), r"pair 'a', query: no file or folder .*nowhere"),
        (PAIR + PAIR, "pair 'a', name: two pairs have this name"),
        (
            PAIR.replace("truth.npy", "short_truth.npy"),
            r"pair 'a', ground_truth: .*reference",
        ),
        (PAIR.replace("target_recall = 0.7\n", ""), "pair 'a', target_recall: missing"),
        (
            PAIR.replace("0.7", "1.5"),
            r"pair 'a', target_recall must be a float in the range \(0\.0, 1\.0\], got 1\.5",
        ),
        (PAIR + "query_frames = [500, 900]\n", r"pair 'a', query_frames: \[500, 900\] must"),
        (
            PAIR + "query_positions = '{folder}/short_xy.csv'\n"
            "reference_positions = '{folder}/xy.csv'\n",
            "pair 'a', query_positions: 500 positions for a traverse of 600 frames",
        ),
        (PAIR + "windows = 'positions'\n", "pair 'a', windows: 'positions' needs"),
        (PAIR + "tolerance = 2\n", "pair 'a', tolerance: give exactly one ground truth"),
        (PAIR + "tune = 'no'\n", "pair 'a', tune: must be true or false"),
        (PAIR + "descriptor = 'thumbnail:patch=x'\n", "pair 'a', descriptor: descriptor 'thumb"),
        (PAIR + "descriptor = 'raw'\n", "pair 'a', descriptor: describes folders of images"),
        ("[defaults]\nname = 'x'\n" + PAIR, "defaults.name is not a key every pair can share"),
        ("[pair]\nname = 'x'\n", "unknown key 'pair'; a benchmark file holds"),
        ("[defaults]\n", r"no \[\[pairs\]\] tables"),
        ("name = ", "is not valid TOML"),
        (
            "[[pairs]]\nname = 'w/1'\ntarget_recall = 0.5\nsynthetic = {}\n",
            "pair name 'w/1': use letters, digits",
        ),
        (
            "[[pairs]]\nname = 'w'\ntarget_recall = 0.5\nsynthetic = { frames = 10 }\n",
            "pair 'w', synthetic.frames: unknown argument of make_traverse_pair",
        ),
        (
            "[[pairs]]\nname = 'w'\ntarget_recall = 0.5\nsynthetic = {}\ntolerance = 1\n",
            "pair 'w', tolerance: a synthetic pair brings its own",
        ),
    ],
)
def test_a_bad_config_is_refused_naming_the_pair_and_the_key(files, tmp_path, text, match):
    folder, _ = files
    config = tmp_path / "benchmark.toml"
    config.write_text(text.replace("{folder}", str(folder)))
    with pytest.raises(ValueError, match=match):
        load_benchmark_config(config)


def test_bad_arguments_are_named(quick):
    good = synthetic("a", 0, quick)
    with pytest.raises(TypeError, match="pairs must be a sequence of BenchmarkPair, got"):
        paper_benchmark(good)
    with pytest.raises(TypeError, match="pairs must hold BenchmarkPair objects, got dict"):
        paper_benchmark([{"name": "a"}])
    with pytest.raises(ValueError, match="pairs must hold at least one BenchmarkPair"):
        paper_benchmark([])
    with pytest.raises(TypeError, match=r"client must be a dask\.distributed Client or None"):
        paper_benchmark([good], client="tcp://127.0.0.1:8786")
    with pytest.raises(
        ValueError, match=r"The 'n_jobs' parameter of paper_benchmark must be .* Got 0 instead"
    ):
        paper_benchmark([good], n_jobs=0)
    with pytest.raises(ValueError, match="pair 'a', colour: unknown option"):
        synthetic("a", 0, {"colour": "red"}).check()
    with pytest.raises(ValueError, match="pair 'a', query: missing"):
        BenchmarkPair("a", 0.7, reference=np.ones((100, 4)), tolerance=1).check()
    with pytest.raises(ValueError, match="pair 'a', query: descriptors must be 2-D"):
        BenchmarkPair(
            "a", 0.7, query=np.ones(100), reference=np.ones((100, 4)), tolerance=1
        ).check()
    with pytest.raises(
        ValueError,
        match="pair 'a', query_frames and chunk_size: 20 query frames, fewer than one chunk of 30",
    ):
        synthetic("a", 0, quick, query_frames=(0, 20)).check()
    short = BenchmarkPair("a", 0.7, query=np.ones((12, 4)), reference=np.ones((12, 4)), tolerance=1)
    with pytest.raises(ValueError, match="pair 'a', query: 12 query frames are too few for the"):
        short.check()
    # Without chunk_size and step, a short route's chunks are chosen: 50 frames are enough.
    BenchmarkPair("a", 0.7, query=np.ones((50, 4)), reference=np.ones((50, 4)), tolerance=1).check()
    with pytest.raises(
        ValueError, match="pair 'a', query and chunk_size: 50 query frames, fewer than one chunk"
    ):
        BenchmarkPair(
            "a",
            0.7,
            query=np.ones((50, 4)),
            reference=np.ones((50, 4)),
            tolerance=1,
            options={"step": 1},
        ).check()


def test_an_empty_result_says_so():
    result = BenchmarkResult(pairs=())
    assert str(result) == "No pair finished."
    assert result.deltas() == {"sects": [], "length": []}
    assert result.to_dict()["pairs"] == [] and result.methods == []


def test_a_pair_of_image_folders_is_described_as_its_descriptor_says(tmp_path, quick):
    Image = pytest.importorskip("PIL.Image")
    rng = np.random.default_rng(1)
    for side in ("query", "reference"):
        (tmp_path / side).mkdir()
        for index in range(20):
            pixels = rng.integers(0, 256, (6, 5), dtype=np.uint8)
            Image.fromarray(pixels).save(tmp_path / side / f"{index}.png")
    config = tmp_path / "benchmark.toml"
    config.write_text(
        """
[defaults]
target_recall = 0.7
chunk_size = 10
tolerance = 1
query = "query"
reference = "reference"

[[pairs]]
name = "raw"
descriptor = "raw"

[[pairs]]
name = "thumbnail"
descriptor = "thumbnail:size=4x8,patch=2"

[[pairs]]
name = "default"
"""
    )
    raw, thumbnail, default = load_benchmark_config(config)
    images = load_image_folder(tmp_path / "query")
    np.testing.assert_array_equal(raw.load().query, images.reshape(20, -1).astype(np.float32))
    np.testing.assert_array_equal(
        thumbnail.load().query,
        PatchNormalizedThumbnail((4, 8), patch_size=2).fit_transform(images),
    )
    np.testing.assert_array_equal(
        default.load().reference,
        PatchNormalizedThumbnail().fit_transform(load_image_folder(tmp_path / "reference")),
    )
    assert raw.load().described == "raw, 30 features"
    assert default.load().described == "thumbnail:size=32x64,patch=4, 2048 features"
    # The pair's report says how its images were described.
    options = {**quick, "chunk_size": 10, "step": 1, "lengths": [1, 3]}
    result = _run.run_pair(BenchmarkPair(**{**vars(raw), "options": options}), "f")
    assert result.report["notes"][0] == "Images described by raw, 30 features."
    # Another descriptor is another pair: a resumed run does not keep the old result.
    assert _run.fingerprint(raw) != _run.fingerprint(
        BenchmarkPair(**{**vars(raw), "descriptor": "hog"})
    )
