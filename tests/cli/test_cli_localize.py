"""The ``skvprseq localize`` command: round trips against the Python API on the real corridor
and Nordland traverses, the position prior, and one-line errors."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from skvprseq import (
    FixedSeqLength,
    OnlineLocalizer,
    PatchNormalizedThumbnail,
    QueryAdaptiveLength,
    aligned_windows,
    ground_truth_from_tolerance,
    make_chunks,
    save_length_rule,
    save_localizer,
    sequence_sweep,
    windows_from_positions,
)
from skvprseq.cli import main
from skvprseq.datasets import load_ground_truth, load_image_folder, make_traverse_pair


def run(args, capsys):
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def read_matches(path):
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    columns = {name: [row[name] for row in rows] for name in rows[0]}
    return {
        name: np.array(values, dtype=np.float32 if name in ("confidence", "score") else np.int64)
        for name, values in columns.items()
    }


def assert_same_matches(matches, result, truth=None):
    np.testing.assert_array_equal(matches["query"], np.arange(len(result)))
    np.testing.assert_array_equal(matches["match"], result.reference)
    np.testing.assert_array_equal(matches["length"], result.length)
    # Written with 9 significant digits: float32 values read back exactly.
    np.testing.assert_array_equal(matches["confidence"], result.confidence)
    np.testing.assert_array_equal(matches["score"], result.score)
    if truth is not None:
        correct = np.asarray(truth[np.arange(len(result)), result.reference]).ravel()
        np.testing.assert_array_equal(matches["correct"], correct.astype(np.int64))


def describe(folder):
    return PatchNormalizedThumbnail().fit_transform(load_image_folder(folder))


@pytest.fixture(scope="module")
def pair_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pair")
    pair = make_traverse_pair(n_frames=300, n_features=64, random_state=2)
    np.save(folder / "query.npy", pair.query)
    np.save(folder / "reference.npy", pair.reference)
    return folder


def test_corridor_images_round_trip(corridor, tmp_path, capsys):
    out = tmp_path / "corridor"
    args = [
        "localize",
        "--query-images",
        corridor / "query",
        "--reference-images",
        corridor / "ref",
        "--ground-truth",
        corridor / "ground_truth_pairs.npy",
        "--window",
        25,
        "--length",
        5,
        "--out",
        out,
        "--no-progress",
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    query, reference = describe(corridor / "query"), describe(corridor / "ref")
    truth = load_ground_truth(corridor / "ground_truth_pairs.npy", 111, 111)
    result = OnlineLocalizer(reference, length=5).localize(query, aligned_windows(111, size=25))
    matches = read_matches(out / "matches.csv")
    assert_same_matches(matches, result, truth)
    # First what was read and how it was described, then the summary.
    lines = text.splitlines()
    assert [line.split(":")[0] for line in lines[:2]] == ["query", "reference"]
    assert "thumbnail:size=32x64,patch=4: 2048 features" in lines[0]
    summary = lines[2]
    recall = matches["correct"].mean()
    assert summary.startswith(f"111 frames: Recall@1 {recall:.3f}, median length 5, ")
    assert summary.endswith(" frames/s")
    assert lines[3] == f"wrote matches.csv to {out}/"
    assert [p.name for p in out.iterdir()] == ["matches.csv"]


@pytest.fixture(scope="module")
def nordland(nordland_folder):
    """Winter (query) and summer (reference) descriptors, and the first half's adaptive model."""
    query, reference = describe(nordland_folder / "winter"), describe(nordland_folder / "summer")
    truth = ground_truth_from_tolerance(len(query), tolerance=2)
    chunks = make_chunks(len(query), size=75, step=75)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        alignment="trailing",
        per_query=True,
        progress=False,
    )
    calibration = slice(0, len(chunks) // 2)
    adaptive = QueryAdaptiveLength(target_recall=0.7).fit(
        sweep.confidence[calibration], sweep.correct[calibration]
    )
    return query, reference, truth, adaptive


@pytest.mark.slow
def test_nordland_with_a_saved_adaptive_localizer(nordland, nordland_folder, tmp_path, capsys):
    query, reference, truth, adaptive = nordland
    localizer = OnlineLocalizer(reference, selector=adaptive)
    model = save_localizer(localizer, tmp_path / "model")
    out = tmp_path / "nordland"
    args = [
        "localize",
        "--model",
        model,
        "--query-images",
        nordland_folder / "winter",
        "--reference-images",
        nordland_folder / "summer",
        "--tolerance",
        2,
        "--window",
        75,
        "--out",
        out,
        "--no-progress",
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    result = localizer.localize(query, aligned_windows(len(query), size=75))
    matches = read_matches(out / "matches.csv")
    assert_same_matches(matches, result, truth)
    assert len(np.unique(matches["length"])) > 1
    assert f"median length {np.median(result.length):g}" in text
    # Conflicting settings are refused rather than silently overridden.
    status, _, err = run([*args[:-3], "--out", tmp_path / "again", "--metric", "euclidean"], capsys)
    assert status == 1 and "--metric euclidean differs from the saved localizer's" in err


@pytest.mark.slow
def test_nordland_with_a_saved_modulator_and_a_fixed_length(
    nordland, nordland_folder, tmp_path, capsys
):
    query, reference, truth, _ = nordland
    model = save_length_rule(FixedSeqLength(9).fit([0], np.ones((1, 11))), tmp_path / "fixed")
    outputs = {}
    for name, option in (("model", ["--model", model]), ("length", ["--length", 9])):
        outputs[name] = tmp_path / name
        args = [
            "localize",
            *option,
            "--query-images",
            nordland_folder / "winter",
            "--reference-images",
            nordland_folder / "summer",
            "--tolerance",
            2,
            "--window",
            75,
            "--out",
            outputs[name],
            "--no-progress",
        ]
        status, _, err = run(args, capsys)
        assert status == 0, err
    result = OnlineLocalizer(reference, length=9).localize(
        query, aligned_windows(len(query), size=75)
    )
    for folder in outputs.values():
        assert_same_matches(read_matches(folder / "matches.csv"), result, truth)


def test_position_prior_without_ground_truth(pair_files, tmp_path, capsys):
    rng = np.random.default_rng(0)
    reference_xy = np.c_[np.arange(300.0), np.zeros(300)]
    query_xy = reference_xy + rng.normal(scale=3.0, size=(300, 2))
    for name, xy in (("query", query_xy), ("reference", reference_xy)):
        np.savetxt(tmp_path / f"{name}.csv", xy, delimiter=",", header="x,y", comments="")
    out = tmp_path / "positions"
    args = [
        "localize",
        "--query",
        pair_files / "query.npy",
        "--reference",
        pair_files / "reference.npy",
        "--query-positions",
        tmp_path / "query.csv",
        "--reference-positions",
        tmp_path / "reference.csv",
        "--radius",
        15,
        "--length",
        3,
        "--metric",
        "euclidean",
        "--out",
        out,
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    query, reference = np.load(pair_files / "query.npy"), np.load(pair_files / "reference.npy")
    windows = windows_from_positions(query_xy, reference_xy, radius=15)
    result = OnlineLocalizer(reference, length=3, metric="euclidean").localize(query, windows)
    matches = read_matches(out / "matches.csv")
    assert "correct" not in matches
    assert_same_matches(matches, result)
    assert "Recall@1 n/a (no ground truth)" in text


def test_existing_output_is_never_overwritten(pair_files, tmp_path, capsys):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    args = ["localize", "--query", pair_files / "query.npy", "--reference"]
    args += [pair_files / "reference.npy", "--window", 20, "--length", 3, "--out", out]
    status, _, err = run(args, capsys)
    assert status == 1
    assert err.count("\n") == 1 and "already exists and is not empty" in err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


@pytest.mark.parametrize(
    "options, message",
    [
        (["--length", 3], "give one prior: --window M, or --query-positions"),
        (["--length", 3, "--window", 20, "--radius", 2], "give one prior"),
        (["--length", 3, "--radius", 2], "positions need --query-positions"),
        (["--window", 20], "give --model DIR (a saved localizer or modulator) or --length L"),
        (["--window", 20, "--length", 3, "--model", "m"], "give --model DIR"),
        (["--window", 20, "--model", "missing"], "is not a folder from save_localizer or"),
        (["--window", 400, "--length", 3], "size=400 is larger than the reference traverse"),
        (["--window", 20, "--length", 301], "--length 301 is longer than the query traverse"),
        (["--window", 20, "--length", 3, "--tolerance", 2, "--ground-truth", "g.npy"], "at most"),
        (["--window", 20, "--length", 3, "--query-frames", "10:400"], "reaches beyond the query"),
        (["--windows", "global", "--window", 20, "--length", 3], "leave it out with global"),
        (["--windows", "tracked", "--prior-radius", 2, "--length", 3], "--prior-radius is a"),
        (["--windows", "tracked", "--window", 400, "--length", 3], "track_window=400 is longer"),
        (["--length", 3, "--prior-radius", 2], "--prior-radius needs --query-positions"),
    ],
)
def test_errors_are_one_line(pair_files, tmp_path, capsys, options, message):
    args = ["localize", "--query", pair_files / "query.npy", "--reference"]
    args += [pair_files / "reference.npy", *options, "--out", tmp_path / "out"]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1, err
    assert message in err
    assert not (tmp_path / "out").exists()


def test_localize_needs_both_traverses(pair_files, tmp_path, capsys):
    args = ["localize", "--query", pair_files / "query.npy", "--window", 20, "--length", 3]
    status, _, err = run([*args, "--out", tmp_path / "out"], capsys)
    assert status == 1 and "localize needs the query and reference traverses" in err


@pytest.mark.slow
def test_help_explains_the_window():
    result = subprocess.run(
        [sys.executable, "-m", "skvprseq.cli", "localize", "--help"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0
    text = " ".join(result.stdout.split())
    assert "a window of M reference frames centered on each query's index-aligned" in text
    assert "trailing sequence" in text


def test_a_failure_part_way_leaves_nothing_behind(pair_files, tmp_path, capsys):
    query = np.load(pair_files / "query.npy")
    query[280, 3] = np.nan  # after the first blocks were written
    np.save(tmp_path / "bad.npy", query)
    out = tmp_path / "out"
    args = ["localize", "--query", tmp_path / "bad.npy", "--reference"]
    args += [pair_files / "reference.npy", "--window", 20, "--length", 3, "--out", out]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert "queries must be finite: row 280 holds NaN or inf" in err
    assert not out.exists()


# The command line passes the arrays through unchanged.


def test_float64_euclidean_descriptors_with_an_offset_match_the_api(tmp_path, capsys):
    # Far from the origin, float32 keeps about 8 of the 9 digits of 1e8 + x: the distances
    # between frames drown in rounding. In float64, as given, they do not.
    pair = make_traverse_pair(n_frames=300, n_features=64, random_state=2)
    query = pair.query.astype(np.float64) + 1e8
    reference = pair.reference.astype(np.float64) + 1e8
    np.save(tmp_path / "query.npy", query)
    np.save(tmp_path / "reference.npy", reference)
    out = tmp_path / "out"
    args = ["localize", "--query", tmp_path / "query.npy", "--reference"]
    args += [tmp_path / "reference.npy", "--window", 25, "--length", 5, "--metric", "euclidean"]
    args += ["--tolerance", 2, "--out", out, "--no-progress"]
    status, text, err = run(args, capsys)
    assert status == 0, err
    localizer = OnlineLocalizer(reference, length=5, metric="euclidean")
    result = localizer.localize(query, aligned_windows(300, size=25))
    truth = ground_truth_from_tolerance(300, tolerance=2)
    matches = read_matches(out / "matches.csv")
    assert_same_matches(matches, result, truth)
    recall = np.mean([abs(int(match) - i) <= 2 for i, match in enumerate(result.reference)])
    assert recall > 0.9  # the float32 copy the command line made gave about 0.2
    assert text.startswith(f"300 frames: Recall@1 {recall:.3f}, median length 5, ")


def test_position_files_must_count_the_frames(pair_files, tmp_path, capsys):
    xy = np.c_[np.arange(300.0), np.zeros(300)]
    np.savetxt(tmp_path / "query.csv", xy, delimiter=",", header="x,y", comments="")
    np.savetxt(tmp_path / "reference.csv", xy[:299], delimiter=",", header="x,y", comments="")
    args = ["localize", "--query", pair_files / "query.npy", "--reference"]
    args += [pair_files / "reference.npy", "--query-positions", tmp_path / "query.csv"]
    args += ["--reference-positions", tmp_path / "reference.csv", "--radius", 3]
    args += ["--length", 3, "--out", tmp_path / "out"]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert "the position files give 300 query and 299 reference positions" in err


def test_tracked_and_global_priors_and_query_frames_equal_the_api(pair_files, tmp_path, capsys):
    query, reference = np.load(pair_files / "query.npy"), np.load(pair_files / "reference.npy")
    for windows, prior in (("tracked", "track"), ("global", "global")):
        out = tmp_path / windows
        args = ["localize", "--query", pair_files / "query.npy", "--reference"]
        args += [pair_files / "reference.npy", "--windows", windows, "--length", 3]
        args += [*(["--window", 31] if windows == "tracked" else []), "--tolerance", 2]
        status, text, err = run([*args, "--query-frames", "40:250", "--out", out], capsys)
        assert status == 0, err
        localizer = OnlineLocalizer(reference, length=3, prior=prior, track_window=31)
        result = localizer.localize(query[40:250])
        matches = read_matches(out / "matches.csv")
        assert_same_matches(matches, result)
        correct = np.abs(result.reference - np.arange(40, 250)) <= 2
        assert f"210 frames (query frames 40:250): Recall@1 {correct.mean():.3f}" in text
        assert ("in a tracked window" in text) == (prior == "track")


def test_query_frames_must_be_a_range(pair_files, tmp_path, capsys):
    args = ["localize", "--query", pair_files / "query.npy", "--reference"]
    args += [pair_files / "reference.npy", "--window", 20, "--length", 3]
    status, _, err = run([*args, "--query-frames", "9:3", "--out", tmp_path / "out"], capsys)
    assert status == 2
    assert "argument --query-frames: expected 0 <= START < STOP, got '9:3'" in err
