"""The command line on real routes: velocities, contrast enhancement, windows where the
route is and resampling by distance, each against the Python API on the same inputs."""

import json
import shlex

import numpy as np
import pytest

import skvprseq as sv
from skvprseq.cli import main


@pytest.fixture(scope="module")
def route_files(tmp_path_factory):
    """A reference route and a query driven at 1.5 times its speed, with positions."""
    folder = tmp_path_factory.mktemp("route")
    rng = np.random.default_rng(0)
    n_reference = 900
    reference = np.cumsum(0.3 * rng.standard_normal((n_reference, 24)), axis=0) + 2.0
    place = np.arange(0, n_reference - 1, 1.5)
    query = reference[np.round(place).astype(int)] + 0.6 * rng.standard_normal((len(place), 24))
    np.save(folder / "query.npy", query.astype(np.float32))
    np.save(folder / "reference.npy", reference.astype(np.float32))
    reference_xy = np.c_[np.arange(n_reference, dtype=float), np.zeros(n_reference)]
    query_xy = np.c_[place + rng.normal(scale=0.3, size=len(place)), np.zeros(len(place))]
    np.savetxt(folder / "query_xy.csv", query_xy, delimiter=",")
    np.savetxt(folder / "reference_xy.csv", reference_xy, delimiter=",")
    rows = np.repeat(np.arange(len(place)), 5)
    cols = (np.round(place).astype(int)[:, None] + np.arange(-2, 3)).ravel()
    inside = (cols >= 0) & (cols < n_reference)
    np.save(folder / "pairs.npy", np.c_[rows[inside], cols[inside]])
    return folder


def run(args, capsys):
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def traverses(folder):
    return ["--query", folder / "query.npy", "--reference", folder / "reference.npy"]


def positions(folder):
    return [
        "--query-positions",
        folder / "query_xy.csv",
        "--reference-positions",
        folder / "reference_xy.csv",
    ]


def test_sweep_with_velocities_contrast_and_gps_windows_equals_the_api(
    route_files, tmp_path, capsys
):
    out = tmp_path / "sweep"
    args = [
        "sweep",
        *traverses(route_files),
        *positions(route_files),
        "--ground-truth",
        route_files / "pairs.npy",
        "--windows",
        "positions",
        "--ref-scale",
        "1.5",
        "--velocities",
        "0.8,1,1.25",
        "--enhance",
        "4",
        "--chunk-size",
        "30",
        "--lengths",
        "1,5,9",
        "--out",
        out,
        "--no-progress",
    ]
    status, _, err = run(args, capsys)
    assert status == 0, err
    query = np.load(route_files / "query.npy")
    reference = np.load(route_files / "reference.npy")
    query_xy = sv.datasets.load_positions(route_files / "query_xy.csv")
    reference_xy = sv.datasets.load_positions(route_files / "reference_xy.csv")
    chunks = sv.chunks_from_positions(
        query_xy, reference_xy, size=30, step=5, reference_size=45, ref_scale=1.5
    )
    truth = sv.as_ground_truth(np.load(route_files / "pairs.npy"), len(query), len(reference))
    expected = sv.sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=[1, 5, 9],
        velocities=(0.8, 1.0, 1.25),
        enhance=4,
    )
    saved = np.load(out / "sweep.npz")
    np.testing.assert_array_equal(saved["recall"], expected.recall)
    np.testing.assert_array_equal(saved["reference_start"], chunks.reference_start)
    assert expected.mean_recall()[-1] > expected.mean_recall()[0]


@pytest.mark.slow
def test_evaluate_chooses_and_reports_the_matching(route_files, tmp_path, capsys):
    out = tmp_path / "report"
    args = [
        "evaluate",
        *traverses(route_files),
        *positions(route_files),
        "--ground-truth",
        route_files / "pairs.npy",
        "--windows",
        "positions",
        "--ref-scale",
        "1.5",
        "--target-recall",
        "0.7",
        "--chunk-size",
        "30",
        "--no-tune",
        "--no-ablation",
        "--out",
        out,
        "--no-progress",
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    matching = json.loads((out / "report.json").read_text())["matching"]
    assert matching["windows"] == "positions" and matching["ref_scale"] == 1.5
    assert len(matching["choice"]["candidates"]) == 6
    assert "Matching: cosine similarity, centered sequences, windows where the positions" in text


def test_resample_thins_both_traverses_by_their_positions(route_files, tmp_path, capsys):
    out = tmp_path / "thinned"
    args = [
        "sweep",
        *traverses(route_files),
        *positions(route_files),
        "--radius",
        "3",
        "--resample",
        "3",
        "--windows",
        "positions",
        "--chunk-size",
        "20",
        "--lengths",
        "1,3",
        "--out",
        out,
        "--no-progress",
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    query_xy = sv.datasets.load_positions(route_files / "query_xy.csv")
    reference_xy = sv.datasets.load_positions(route_files / "reference_xy.csv")
    kept_query = sv.resample_by_distance(query_xy, 3.0)
    kept_reference = sv.resample_by_distance(reference_xy, 3.0)
    assert f"{len(kept_query)} of {len(query_xy)} query" in text
    query = np.load(route_files / "query.npy")[kept_query]
    reference = np.load(route_files / "reference.npy")[kept_reference]
    truth = sv.ground_truth_from_positions(
        query_xy[kept_query], reference_xy[kept_reference], radius=3.0
    )
    chunks = sv.chunks_from_positions(
        query_xy[kept_query], reference_xy[kept_reference], size=20, step=5
    )
    expected = sv.sequence_sweep(query, reference, truth, chunks, lengths=[1, 3])
    np.testing.assert_array_equal(np.load(out / "sweep.npz")["recall"], expected.recall)


def test_localize_with_velocities_and_contrast_equals_the_api(route_files, tmp_path, capsys):
    out = tmp_path / "matches"
    args = [
        "localize",
        *traverses(route_files),
        *positions(route_files),
        "--radius",
        "20",
        "--length",
        "9",
        "--velocities",
        "0.8,1,1.25",
        "--enhance",
        "3",
        "--ref-scale",
        "1.5",
        "--out",
        out,
        "--no-progress",
    ]
    status, _, err = run(args, capsys)
    assert status == 0, err
    query = np.load(route_files / "query.npy")
    reference = np.load(route_files / "reference.npy")
    windows = sv.windows_from_positions(
        sv.datasets.load_positions(route_files / "query_xy.csv"),
        sv.datasets.load_positions(route_files / "reference_xy.csv"),
        radius=20.0,
    )
    expected = sv.OnlineLocalizer(
        reference, length=9, velocities=(0.8, 1.0, 1.25), enhance=3, ref_scale=1.5
    ).localize(query, windows)
    matches = np.loadtxt(out / "matches.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(matches[:, 1], expected.reference)


@pytest.mark.parametrize(
    ("command", "extra", "message"),
    [
        ("sweep", ["--tolerance", "2", "--velocities", "auto"], "--velocities auto chooses"),
        ("sweep", ["--tolerance", "2", "--enhance", "auto"], "--enhance auto chooses"),
        ("sweep", ["--tolerance", "2", "--resample", "2"], "--resample thins the traverses"),
        ("sweep", ["--tolerance", "2", "--windows", "positions"], "--windows positions needs"),
        ("sweep", ["--tolerance", "2", "--velocities", "1,-1"], "expected 'auto' or"),
        (
            "sweep",
            ["--tolerance", "2", "--enhance", "0"],
            "expected 'auto', 'none' or an int in the range [1,",
        ),
        ("sweep", ["--tolerance", "2", "--speed-range", "1.6,0.6"], "0 < LO < HI"),
        ("sweep", ["--tolerance", "2", "--speed-range", "0,1.6"], "0 < LO < HI"),
        ("sweep", ["--tolerance", "2", "--speed-range", "0.6,inf"], "0 < LO < HI"),
        ("sweep", ["--tolerance", "2", "--speed-range", "0.6"], "expected two numbers LO,HI"),
        (
            "sweep",
            ["--tolerance", "2", "--speed-range", "0.6,1.6", "--velocities", "1"],
            "give --velocities or --speed-range, not both",
        ),
        ("sweep", ["--radius", "2", "--resample", "900"], "keeps 1 of the 600 query frames"),
        ("localize", ["--length", "3", "--windows", "ground-truth"], "no ground-truth windows"),
        ("sweep", ["--tolerance", "2", "--windows", "tracked"], "evaluate calibrates inside"),
        ("sweep", ["--tolerance", "2", "--windows", "global"], "--windows global runs a"),
    ],
)
def test_route_options_are_checked(route_files, tmp_path, capsys, command, extra, message):
    needs_positions = any(option in extra for option in ("--radius",))
    args = [command, *traverses(route_files), *extra, "--out", tmp_path / "x", "--no-progress"]
    if needs_positions:
        args += positions(route_files)
    status, _, err = run(args, capsys)
    assert status != 0
    assert message in err
    assert not (tmp_path / "x").exists()


def test_tolerance_is_refused_with_resample(route_files, tmp_path, capsys):
    args = [
        "sweep",
        *traverses(route_files),
        *positions(route_files),
        "--tolerance",
        "2",
        "--resample",
        "2",
        "--chunk-size",
        "20",
        "--out",
        tmp_path / "x",
    ]
    status, _, err = run(args, capsys)
    assert status == 1 and "--tolerance assumes frame-aligned traverses" in err


@pytest.mark.slow
def test_the_printed_line_of_a_position_calibration_has_the_priors_own_radius(
    route_files, tmp_path, capsys
):
    # The ground truth by positions within 3 m; the windows where the positions put the
    # route, 45 reference frames each (chunks of 30 query frames at ref_scale 1.5).
    out = tmp_path / "evaluated"
    args = ["evaluate", *traverses(route_files), *positions(route_files), "--radius", "3"]
    args += ["--windows", "positions", "--ref-scale", "1.5", "--chunk-size", "30"]
    args += ["--target-recall", "0.7", "--no-tune", "--no-ablation", "--velocities", "1"]
    args += ["--enhance", "none", "--alignment", "trailing", "--no-progress"]
    status, text, err = run([*args, "--save-models", "--out", out], capsys)
    assert status == 0, err
    command = shlex.split(text.splitlines()[-1])
    # Half the windows' 45 frames at the reference's 1 m spacing; --radius is the ground
    # truth's, as in evaluate.
    assert command[command.index("--prior-radius") + 1] == "22.5"
    assert command[command.index("--radius") + 1] == "3"
    query_xy = sv.datasets.load_positions(route_files / "query_xy.csv")
    reference_xy = sv.datasets.load_positions(route_files / "reference_xy.csv")
    sizes = np.diff(sv.windows_from_positions(query_xy, reference_xy, radius=22.5), axis=1)
    assert abs(np.median(sizes) - 45) <= 1
    status, printed, err = run([*command[1:], "--out", tmp_path / "run"], capsys)
    assert status == 0, err
    assert "Recall@1 n/a" not in printed


@pytest.mark.slow
def test_evaluate_chooses_the_chunks_of_a_short_route_and_says_so(tmp_path, capsys):
    from skvprseq.evaluation._chunk_sizing import short_route_chunks

    rng = np.random.default_rng(2)
    reference = np.cumsum(rng.standard_normal((150, 16)), axis=0).astype(np.float32)
    np.save(tmp_path / "r.npy", reference)
    np.save(tmp_path / "q.npy", reference + rng.standard_normal(reference.shape).astype("f4"))
    args = [
        "evaluate", "--query", tmp_path / "q.npy", "--reference", tmp_path / "r.npy",
        "--tolerance", 1, "--target-recall", 0.7, "--lengths", "1,3", "--velocities", 1,
        "--enhance", "none", "--no-ablation", "--no-tune", "--no-progress",
    ]  # fmt: skip
    status, out, _ = run([*args, "--out", tmp_path / "auto"], capsys)
    size, step, note = short_route_chunks(150)
    assert status == 0 and (size, step) == (17, 1)
    assert "chunks: 17 frames every 1, chosen for a short route" in out
    assert note in out  # the report's note says why
    report = json.loads((tmp_path / "auto" / "report.json").read_text())
    assert sum(report["split_sizes"].values()) == 150 - 17 + 1
    status, out, _ = run(
        [*args, "--chunk-size", 30, "--step", 3, "--out", tmp_path / "given"], capsys
    )
    assert status == 0 and "chosen" not in out
    report = json.loads((tmp_path / "given" / "report.json").read_text())
    assert sum(report["split_sizes"].values()) == (150 - 30) // 3 + 1


def test_sweep_with_candidates_equals_the_api(route_files, tmp_path, capsys):
    out = tmp_path / "candidates"
    common = [
        "sweep",
        *traverses(route_files),
        "--ground-truth",
        route_files / "pairs.npy",
        "--ref-scale",
        "1.5",
        "--velocities",
        "0.8,1,1.25",
        "--chunk-size",
        "200",
        "--step",
        "50",
        "--lengths",
        "1,5,9",
        "--no-progress",
    ]
    status, _, err = run([*common, "--candidates", "3", "--out", out], capsys)
    assert status == 0, err
    query = np.load(route_files / "query.npy")
    reference = np.load(route_files / "reference.npy")
    truth = sv.as_ground_truth(np.load(route_files / "pairs.npy"), len(query), len(reference))
    chunks = sv.make_chunks(
        len(query), size=200, step=50, n_reference=len(reference), ref_scale=1.5
    )
    expected = sv.sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=[1, 5, 9],
        velocities=(0.8, 1.0, 1.25),
        candidates=3,
    )
    np.testing.assert_array_equal(np.load(out / "sweep.npz")["recall"], expected.recall)
    status, _, err = run([*common, "--index", "faiss", "--out", tmp_path / "no"], capsys)
    assert status != 0
    assert "--index chooses how --candidates finds its matches" in err


@pytest.mark.slow
def test_sweep_over_dask_workers_equals_the_sweep_in_process(route_files, tmp_path, capsys):
    common = [
        "sweep",
        *traverses(route_files),
        "--ground-truth",
        route_files / "pairs.npy",
        "--ref-scale",
        "1.5",
        "--chunk-size",
        "200",
        "--step",
        "50",
        "--lengths",
        "1,5",
        "--candidates",
        "3",
        "--no-progress",
    ]
    status, _, err = run([*common, "--out", tmp_path / "here"], capsys)
    assert status == 0, err
    status, _, err = run([*common, "--workers", "1", "--out", tmp_path / "there"], capsys)
    assert status == 0, err
    here, there = (np.load(tmp_path / name / "sweep.npz") for name in ("here", "there"))
    np.testing.assert_array_equal(there["recall"], here["recall"])


def test_sweep_workers_need_candidates(route_files, tmp_path, capsys):
    args = ["sweep", *traverses(route_files), "--ground-truth", route_files / "pairs.npy"]
    status, _, err = run([*args, "--workers", "1", "--out", tmp_path / "no"], capsys)
    assert status != 0
    assert "give --candidates K" in err


def test_sweep_and_localize_with_a_speed_range_equal_the_api(route_files, tmp_path, capsys):
    query = np.load(route_files / "query.npy")
    reference = np.load(route_files / "reference.npy")
    common = [*traverses(route_files), "--ref-scale", "1.5", "--speed-range", "0.6,1.6"]
    args = ["sweep", *common, "--tolerance", "2", "--chunk-size", "30", "--lengths", "1,5,9"]
    status, _, err = run([*args, "--out", tmp_path / "sweep", "--no-progress"], capsys)
    assert status == 0, err
    chunks = sv.make_chunks(len(query), size=30, step=5, n_reference=len(reference), ref_scale=1.5)
    truth = sv.ground_truth_from_tolerance(len(query), len(reference), tolerance=2)
    expected = sv.sequence_sweep(
        query, reference, truth, chunks, lengths=[1, 5, 9], speed_range=(0.6, 1.6)
    )
    np.testing.assert_array_equal(
        np.load(tmp_path / "sweep" / "sweep.npz")["recall"], expected.recall
    )
    args = ["localize", *common, *positions(route_files), "--radius", "20", "--length", "9"]
    status, _, err = run([*args, "--out", tmp_path / "matches", "--no-progress"], capsys)
    assert status == 0, err
    windows = sv.windows_from_positions(
        sv.datasets.load_positions(route_files / "query_xy.csv"),
        sv.datasets.load_positions(route_files / "reference_xy.csv"),
        radius=20.0,
    )
    located = sv.OnlineLocalizer(
        reference, length=9, speed_range=(0.6, 1.6), ref_scale=1.5
    ).localize(query, windows)
    matches = np.loadtxt(tmp_path / "matches" / "matches.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(matches[:, 1], located.reference)
