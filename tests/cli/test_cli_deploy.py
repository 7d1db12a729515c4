"""From evaluation to the robot: ``evaluate --save-models`` saves the length rules it chose,
``localize --model`` runs them, frame by frame as the protocol's test part predicted."""

import csv
import json
import shlex

import numpy as np
import pytest

from skvprseq import (
    FixedSeqLength,
    OnlineLocalizer,
    SeqLengthModulator,
    ground_truth_from_tolerance,
    make_chunks,
    paper_pipeline,
    save_length_rule,
    save_localizer,
    sequence_sweep,
)
from skvprseq.cli import main
from skvprseq.datasets import make_traverse_pair

N_FRAMES, CHUNK = 900, 41
# The fast protocol on a pair where Ours' and Adaptive's lengths change along the route.
PROTOCOL = ["--tolerance", 2, "--target-recall", 0.7, "--chunk-size", CHUNK, "--no-tune"]
PROTOCOL += ["--no-ablation", "--velocities", 1, "--enhance", "none", "--no-progress"]


def run(args, capsys):
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def read_matches(path):
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    return {
        name: np.array(
            [row[name] for row in rows], dtype=np.float32 if name == "confidence" else int
        )
        for name in ("match", "length", "confidence", "correct")
    }


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pair")
    pair = make_traverse_pair(n_frames=N_FRAMES, n_features=64, random_state=1)
    np.save(folder / "query.npy", pair.query)
    np.save(folder / "reference.npy", pair.reference)
    return folder, pair.query, pair.reference


def traverses(folder):
    return ["--query", folder / "query.npy", "--reference", folder / "reference.npy"]


def plain_trailing_match(query, reference, i, start, length):
    """The definition: the trailing sequence of query ``i`` against each candidate of
    ``[start, start + CHUNK)``, mean cosine similarity over the frames inside both traverses,
    the best candidate (ties to the smallest)."""
    q = query / np.linalg.norm(query, axis=1, keepdims=True)
    r = reference / np.linalg.norm(reference, axis=1, keepdims=True)
    scores = []
    for j in range(start, start + CHUNK):
        terms = [q[i - k] @ r[j - k] for k in range(length) if i - k >= 0 and j - k >= 0]
        scores.append(np.mean(np.asarray(terms, dtype=np.float64)))
    return start + int(np.argmax(scores))


@pytest.mark.slow
def test_evaluate_trailing_then_localize_gives_the_protocols_test_part(pair, tmp_path, capsys):
    folder, query, reference = pair
    out = tmp_path / "evaluated"
    args = ["evaluate", *traverses(folder), *PROTOCOL, "--alignment", "trailing"]
    status, text, err = run([*args, "--save-models", "--out", out], capsys)
    assert status == 0, err
    assert "look at future frames" not in err  # trailing: nothing to warn about
    report = json.loads((out / "report.json").read_text())
    grid = np.array(report["lengths"])
    # The protocol's sweep (the one of sweep.npz), with the per-query outcomes it kept.
    chunks = make_chunks(N_FRAMES, size=CHUNK, step=5)
    truth = ground_truth_from_tolerance(N_FRAMES, tolerance=2)
    sweep = sequence_sweep(
        query, reference, truth, chunks, alignment="trailing", per_query=True, progress=False
    )
    np.testing.assert_array_equal(sweep.recall, np.load(out / "sweep.npz")["recall"])
    n_test = report["split_sizes"]["test"]
    test = np.arange(len(chunks) - n_test, len(chunks))
    # Online, each query has one window; a test chunk's centre query has the chunk's own
    # reference window as its centered window (--window CHUNK), so it is compared there. The
    # localizer runs the whole query traverse: the test part's sequences start in the
    # calibration part, as the sweep's do.
    centre = CHUNK // 2
    queries = chunks.query_start[test] + centre
    fixed = {row["name"]: row["median_length"] for row in report["rows"]}["Fixed (Train Len)"]
    expected_lengths = {
        "fixed-train-len": np.full(n_test, fixed),
        "ours": np.array(report["test_chunks"]["lengths"]["Ours"]),
        "adaptive-query": np.array(report["test_chunks"]["lengths"]["Adaptive (query)"])[:, centre],
    }
    assert len(np.unique(expected_lengths["ours"])) > 1
    assert len(np.unique(expected_lengths["adaptive-query"])) > 3
    for name, lengths in expected_lengths.items():
        localized = tmp_path / name
        args = ["localize", "--model", out / "models" / name, *traverses(folder)]
        args += ["--window", CHUNK, "--tolerance", 2, "--no-progress", "--out", localized]
        status, printed, err = run(args, capsys)
        assert status == 0, err
        assert printed.splitlines()[0].endswith(
            "calibrated with trailing sequences, as localize matches them"
        )
        matches = {k: v[queries] for k, v in read_matches(localized / "matches.csv").items()}
        np.testing.assert_array_equal(matches["length"], lengths, err_msg=name)
        columns = np.searchsorted(grid, lengths)
        np.testing.assert_array_equal(matches["correct"], sweep.correct[test, centre, columns])
        # Similarities from products of other shapes: an ulp of float32 apart (OnlineLocalizer).
        np.testing.assert_allclose(
            matches["confidence"], sweep.confidence[test, centre, columns], rtol=1e-5, atol=1e-6
        )
        plain = [
            plain_trailing_match(query, reference, i, start, length)
            for i, start, length in zip(queries, chunks.reference_start[test], lengths)
        ]
        np.testing.assert_array_equal(matches["match"], plain, err_msg=name)
    # The summary ends with the localize line of the recommended model, which runs as printed.
    lines = text.splitlines()
    assert lines[-2].startswith("Its Recall@1 on the test part (query frames ")
    assert lines[-2].endswith(". To localize with it:")
    assert lines[-4].startswith("Recommended: ") and "on the calibration part" in lines[-4]
    assert lines[-3].startswith("On the test part, which the choice did not see: ")
    command = shlex.split(lines[-1])
    assert command[:3] == ["skvprseq", "localize", "--model"]
    first = chunks.query_start[test[0]]
    assert command[4:] == [
        *map(str, traverses(folder)),
        "--window",
        str(CHUNK),
        "--tolerance",
        "2",
        "--query-frames",
        f"{first}:{chunks.query_start[test[-1]] + CHUNK}",
    ]
    method = lines[-4].removeprefix("Recommended: ").split(",")[0]
    assert f"  {method}: {command[3]}" in lines
    status, _, err = run([*command[1:], "--out", tmp_path / "recommended"], capsys)
    assert status == 0, err


@pytest.mark.slow
def test_centered_calibration_is_saved_with_a_warning_and_the_calibrated_rows(
    pair, tmp_path, capsys
):
    folder, _, reference = pair
    out = tmp_path / "evaluated"
    args = ["evaluate", *traverses(folder), *PROTOCOL, "--coverage", 0.7, "--save-models"]
    status, _, err = run([*args, "--out", out], capsys)
    assert status == 0, err
    assert (
        "skvprseq: warning: the saved models' lengths were measured with centered sequences, "
        "which look at future frames; online, localize matches trailing ones, which may need "
        "longer sequences to reach the target: to deploy, calibrate with evaluate --alignment "
        "trailing"
    ) in err
    names = ["fixed-train-len", "ours", "adaptive-query", "fixed-calibrated", "ours-calibrated"]
    names.append("adaptive-calibrated")
    assert sorted(p.name for p in (out / "models").iterdir()) == sorted(names)
    report = json.loads((out / "report.json").read_text())
    for name in names:
        manifest = json.loads((out / "models" / name / "localizer.json").read_text())
        assert manifest["calibration"] == {"alignment": "centered"}
        settings = manifest["localizer"]
        assert settings["lengths"] == report["lengths"]
        assert settings["exclusion"] == 2 and settings["n_features"] == reference.shape[1]
        matching = report["matching"]
        assert [settings[k] for k in ("metric", "velocities", "ref_scale", "enhance")] == [
            matching[k] for k in ("metric", "velocities", "ref_scale", "enhance")
        ]
    localized = tmp_path / "localized"
    args = ["localize", "--model", out / "models" / "ours-calibrated", *traverses(folder)]
    status, printed, err = run([*args, "--window", CHUNK, "--out", localized], capsys)
    assert status == 0, err
    assert printed.splitlines()[0] == (
        f"model {out / 'models' / 'ours-calibrated'} (SeqLengthModulator): calibrated with "
        "centered sequences, which look at future frames: online its lengths may fall short; "
        "calibrate with evaluate --alignment trailing to deploy"
    )


def test_save_models_needs_descriptors(pair, tmp_path, capsys):
    folder, query, reference = pair
    np.save(tmp_path / "similarity.npy", query[:, :2] @ reference[:, :2].T)
    args = ["evaluate", "--reference", folder / "reference.npy", "--similarity"]
    args += [tmp_path / "similarity.npy", *PROTOCOL, "--save-models", "--out", tmp_path / "out"]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert "--save-models needs the descriptors the models will localize with" in err
    assert not (tmp_path / "out").exists()


@pytest.fixture
def protocol_runs(monkeypatch):
    """Stand in for the protocol: a run that got past the command's checks says so."""
    import skvprseq.evaluation

    def protocol(*args, **kwargs):
        raise KeyboardInterrupt  # stops the command at once, as Ctrl-C would

    monkeypatch.setattr(skvprseq.evaluation, "paper_protocol", protocol)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--velocities", 1],
            "--save-models: the saved localizers would match sequences of up to 901 frames "
            "(--lengths), longer than the 900 a reference of 900 frames holds at a slope of 1 "
            "reference frame per query frame (--ref-scale x the slowest velocity): give "
            "--lengths up to 900",
        ),
        (
            ["--velocities", "auto"],
            "longer than the 900 a reference of 900 frames holds at a slope of 1 reference "
            "frame per query frame (--ref-scale x the slowest velocity, of the straight "
            "sequences --velocities auto may choose): give --lengths up to 900",
        ),
    ],
)
def test_save_models_refuses_lengths_the_localizers_cannot_hold_before_any_work(
    pair, tmp_path, capsys, protocol_runs, extra, message
):
    folder, _, _ = pair
    args = ["evaluate", *traverses(folder), *PROTOCOL, "--lengths", "1,3,901", *extra]
    status, _, err = run([*args, "--save-models", "--out", tmp_path / "out"], capsys)
    assert status == 1 and err.count("\n") == 1, err
    assert message in err
    assert not (tmp_path / "out").exists()
    # At a slope of 0.5 the reference holds 1800 frames: the protocol runs (and is stopped).
    args += ["--ref-scale", 0.5, "--save-models", "--out", tmp_path / "slower"]
    status, _, err = run(args, capsys)
    assert status == 130 and "--save-models" not in err
    # Without --save-models, nothing is saved: the lengths are the sweep's to take.
    status, _, err = run([*args[:-3], "--out", tmp_path / "unsaved"], capsys)
    assert status == 130


@pytest.mark.parametrize("n_reference", [1, 2, 7, 900])
@pytest.mark.parametrize("velocities", [(1.0,), (0.6, 1.6), (1.25,), (3.0,)])
@pytest.mark.parametrize("ref_scale", [1.0, 0.37, 2.0])
def test_the_longest_savable_length_is_the_localizers(n_reference, velocities, ref_scale):
    from skvprseq.cli._models import longest_savable

    reference = np.ones((n_reference, 1), dtype=np.float32)
    limit = longest_savable(n_reference, velocities, ref_scale)
    settings = {"velocities": velocities, "ref_scale": ref_scale, "lengths": [1]}
    OnlineLocalizer(reference, length=limit, **settings)
    with pytest.raises(ValueError, match="longer than the"):
        OnlineLocalizer(reference, length=limit + 1, **settings)


@pytest.fixture(scope="module")
def models(pair, tmp_path_factory):
    """An evaluate-like output folder holding two saved localizers, and a save_length_rule
    folder of a paper model fitted on 32 features."""
    reference = pair[2]
    evaluated = tmp_path_factory.mktemp("evaluated")
    (evaluated / "report.json").write_text("{}")
    for length in (3, 5):
        localizer = OnlineLocalizer(reference[:, :32], length=length)
        save_localizer(localizer, evaluated / "models" / f"fixed-{length}", alignment="trailing")
    windows = make_chunks(N_FRAMES, size=CHUNK, step=40).reference_windows(reference[:, :32])
    model = paper_pipeline(regress__max_epochs=1, regress__progress=False, select__alpha=0.0)
    recall = np.random.default_rng(0).random((len(windows), 11))
    modulator = SeqLengthModulator(model, target_recall=0.5).fit(windows, recall)
    return evaluated, save_length_rule(modulator, evaluated / "modulator")


@pytest.mark.parametrize(
    "model, message",
    [
        (
            lambda evaluated, _: evaluated,
            "holds saved models, not one: give one of {e}/models/fixed-3, {e}/models/fixed-5",
        ),
        (
            lambda evaluated, _: evaluated / "models",
            "holds saved models, not one: give one of {e}/models/fixed-3, {e}/models/fixed-5",
        ),
        (
            lambda evaluated, _: evaluated / "models" / "fixed-3",
            "reference has 64 features but the localizer was saved for 32",
        ),
        (
            lambda _, modulator: modulator,
            "the reference has 64 features but the model in {m} was fitted on 32",
        ),
        (
            lambda evaluated, _: evaluated / "report.json",
            "--model {e}/report.json is not a folder from save_localizer or save_length_rule",
        ),
    ],
    ids=["output folder", "models folder", "localizer features", "modulator features", "file"],
)
def test_a_model_of_another_kind_is_one_line(pair, models, tmp_path, capsys, model, message):
    folder = pair[0]
    evaluated, modulator = models
    args = ["localize", "--model", model(evaluated, modulator), *traverses(folder)]
    status, _, err = run([*args, "--window", CHUNK, "--out", tmp_path / "out"], capsys)
    assert status == 1 and err.count("\n") == 1, err
    assert message.format(e=evaluated, m=modulator) in err
    assert not (tmp_path / "out").exists()


def test_a_save_without_its_alignment_says_so(pair, tmp_path, capsys):
    folder = pair[0]
    model = save_length_rule(FixedSeqLength(3).fit([0], np.ones((1, 11))), tmp_path / "fixed")
    args = ["localize", "--model", model, *traverses(folder), "--window", CHUNK]
    status, printed, err = run([*args, "--out", tmp_path / "out"], capsys)
    assert status == 0, err
    assert printed.splitlines()[0] == (
        f"model {model} (FixedSeqLength): its calibration's sequence alignment is not recorded "
        "in the save"
    )


def printed_recall(text):
    """The test part's Recall@1 evaluate printed for the recommended rule, and its command."""
    lines = text.splitlines()
    (recommended,) = [line for line in lines if line.startswith("Its Recall@1 on the test part")]
    recall = recommended.split(") was ")[1].split(" ")[0].rstrip(".")
    return float(recall), shlex.split(lines[-1])


@pytest.mark.slow
@pytest.mark.parametrize("windows", ["linear", "tracked", "global", "ground-truth"])
def test_the_printed_localize_line_reproduces_the_test_parts_recall(
    pair, tmp_path, capsys, windows
):
    folder, _, _ = pair
    out = tmp_path / "evaluated"
    args = ["evaluate", *traverses(folder), *PROTOCOL, "--alignment", "trailing"]
    status, text, err = run([*args, "--windows", windows, "--save-models", "--out", out], capsys)
    assert status == 0, err
    recall, command = printed_recall(text)
    # A prior a robot has: never the ground truth's windows; the track for them, with a note.
    expected = {"linear": "--window", "tracked": "tracked", "global": "global"}
    expected["ground-truth"] = "tracked"
    assert expected[windows] in command
    assert ("(note: the rules were calibrated in windows centered on the ground truth" in text) == (
        windows == "ground-truth"
    )
    assert command[command.index("--tolerance") + 1] == "2"
    status, printed, err = run([*command[1:], "--no-progress", "--out", tmp_path / "run"], capsys)
    assert status == 0, err
    localized = float(printed.split("Recall@1 ")[1].split(",")[0])
    if windows != "ground-truth":  # calibrated inside the windows the robot will search
        assert abs(localized - recall) <= 0.02, (windows, recall, localized)
