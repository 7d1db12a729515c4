import json
import subprocess
import sys

import numpy as np
import pytest

from skvprseq.cli import FIGURES, main
from skvprseq.datasets import make_traverse_pair

ROWS = [
    "No Seq",
    "Ours",
    "Fixed (Train Len)",
    "Fixed (Match Len)",
    "Fixed (Match Sects)",
    "Adaptive (query)",
]


@pytest.fixture(scope="module")
def pair_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pair")
    pair = make_traverse_pair(n_frames=900, n_features=64, random_state=1)
    np.save(folder / "query.npy", pair.query)
    np.save(folder / "reference.npy", pair.reference)
    rows, cols = pair.ground_truth.nonzero()
    np.save(folder / "pairs.npy", np.c_[rows, cols])
    return folder


def run(args, capsys):
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def evaluate_args(folder, out, *extra):
    return [
        "evaluate",
        "--query",
        folder / "query.npy",
        "--reference",
        folder / "reference.npy",
        "--ground-truth",
        folder / "pairs.npy",
        "--target-recall",
        "0.7",
        "--chunk-size",
        "40",
        "--out",
        out,
        "--no-progress",
        *extra,
    ]


@pytest.mark.slow
def test_evaluate_writes_the_report_and_figures(pair_files, tmp_path, capsys):
    out = tmp_path / "report"
    status, text, err = run(evaluate_args(pair_files, out, "--no-tune"), capsys)
    assert status == 0, err
    for row in ROWS:
        assert f"\n{row} " in text
    report = json.loads((out / "report.json").read_text())
    assert [row["name"] for row in report["rows"]] == ROWS
    assert report["target_recall"] == 0.7 and report["tuning"] is None
    assert set(FIGURES) <= {p.name for p in out.iterdir()}
    assert (out / "report.md").read_text().count("| Ours |") == 1
    sweep = np.load(out / "sweep.npz")
    assert sweep["recall"].shape == (len(sweep["query_start"]), 11)


def test_existing_output_is_never_overwritten(pair_files, tmp_path, capsys):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    status, _, err = run(evaluate_args(pair_files, out), capsys)
    assert status == 1
    assert err.count("\n") == 1 and "already exists and is not empty" in err
    assert (out / "keep.txt").read_text() == "mine"
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_sweep_prints_the_table_and_writes_its_figures(pair_files, tmp_path, capsys):
    out = tmp_path / "sweep"
    args = [
        "sweep",
        "--query",
        pair_files / "query.npy",
        "--reference",
        pair_files / "reference.npy",
        "--tolerance",
        "2",
        "--target-recall",
        "0.6",
        "--lengths",
        "1,2,5,9",
        "--alignment",
        "trailing",
        "--out",
        out,
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    assert "% chunks >= 0.6" in text and "median required length" in text
    assert {"recall_sweep.png", "required_lengths.png", "sweep.npz"} <= {
        p.name for p in out.iterdir()
    }
    assert np.load(out / "sweep.npz")["lengths"].tolist() == [1, 2, 5, 9]


@pytest.mark.parametrize(
    "change, message",
    [
        (["--query", "missing.npy"], "missing.npy"),
        (["--ground-truth", "pairs.txt.gz"], "pairs.txt.gz"),
        (["--target-recall", "1.5"], None),
        (["--lengths", "3,1"], "strictly increasing"),
        (["--lengths", "3,5"], "must start at 1"),
        (["--chunk-size", "5000"], "larger than the query traverse"),
        (["--tolerance", "2"], "exactly one ground truth"),
    ],
)
def test_errors_are_one_line(pair_files, tmp_path, capsys, change, message):
    args = evaluate_args(pair_files, tmp_path / "out")
    for flag, value in zip(change[::2], change[1::2]):
        position = args.index(flag) if flag in args else None
        if position is None:
            args += [flag, value]
        else:
            args[position + 1] = value if flag != "--query" else tmp_path / value
    if message is None:  # argparse's own usage error
        with pytest.raises(SystemExit) as exit_info:
            main([str(a) for a in args])
        assert exit_info.value.code == 2
        assert "expected a number in (0, 1]" in capsys.readouterr().err
        return
    status, _, err = run(args, capsys)
    assert status == 1
    assert err.startswith("skvprseq evaluate: error:") and err.count("\n") == 1
    assert message in err
    assert not (tmp_path / "out").exists()


def test_frame_counts_must_match_the_ground_truth(pair_files, tmp_path, capsys):
    np.save(tmp_path / "short.npy", np.load(pair_files / "query.npy")[:500])
    args = evaluate_args(pair_files, tmp_path / "out")
    args[args.index("--query") + 1] = tmp_path / "short.npy"
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert "ground_truth" in err or "query indices" in err


@pytest.mark.slow
def test_demo_runs_the_whole_protocol(tmp_path, capsys):
    out = tmp_path / "demo"
    status, text, err = run(
        ["demo", "--frames", 1200, "--features", 64, "--out", out, "--no-ablation"], capsys
    )
    assert status == 0, err
    assert "synthetic pair: 1200 frames x 64 features" in text
    report = json.loads((out / "report.json").read_text())
    assert [row["name"] for row in report["rows"]] == ROWS
    # The protocol's single gamma, with its mean margin on the folds.
    assert report["tuning"]["best_params"] == {"estimator__regress__gamma": 0.3}
    (candidate,) = report["tuning"]["candidates"]
    assert (
        "On the calibration chunks (5 blocked folds), gamma=0.3 has a mean margin of "
        f"{candidate['margin']:+.1f} points above the operating curve."
    ) in text


@pytest.mark.slow
def test_corridor_images_end_to_end(corridor, tmp_path, capsys):
    out = tmp_path / "corridor-report"
    args = [
        "evaluate",
        "--query-images",
        corridor / "query",
        "--reference-images",
        corridor / "ref",
        "--ground-truth",
        corridor / "ground_truth_pairs.npy",
        "--target-recall",
        "0.6",
        "--chunk-size",
        "25",
        "--step",
        "2",
        "--out",
        out,
        "--no-progress",
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    assert "Not tuned: 22 calibration chunks" in text
    report = json.loads((out / "report.json").read_text())
    assert report["split_sizes"] == {"train": 13, "valid": 9, "test": 22}
    assert set(FIGURES) <= {p.name for p in out.iterdir()}


def test_pickled_ground_truth_needs_consent(corridor, tmp_path, capsys):
    args = [
        "sweep",
        "--similarity",
        corridor / "similarity" / "HybridNet.npy",
        "--ground-truth",
        corridor / "ground_truth_new.npy",
        "--chunk-size",
        "25",
        "--out",
        tmp_path / "out",
    ]
    status, _, err = run(args, capsys)
    assert status == 1 and "pickle" in err and err.count("\n") == 1
    status, text, err = run([*args, "--allow-pickle"], capsys)
    assert status == 0, err
    assert "18 chunks of 25 frames" in text  # step 5 over 111 frames


@pytest.mark.slow
def test_help_lists_every_command():
    result = subprocess.run(
        [sys.executable, "-m", "skvprseq.cli", "--help"], capture_output=True, text=True
    )
    assert result.returncode == 0
    for command in ("demo", "evaluate", "sweep"):
        assert command in result.stdout


# Issue 11: too few demo frames, unbounded lengths.


def test_issue11_demo_with_too_few_frames_names_the_frames(tmp_path, capsys):
    status, _, err = run(["demo", "--frames", 10, "--out", tmp_path / "out"], capsys)
    assert status == 1 and err.count("\n") == 1
    assert "--frames 10 is too few for windows of --chunk-size 75 frames" in err
    assert not (tmp_path / "out").exists()


def test_issue11_lengths_beyond_the_traverses_are_one_line(pair_files, tmp_path, capsys):
    args = [
        "sweep",
        "--query",
        pair_files / "query.npy",
        "--reference",
        pair_files / "reference.npy",
        "--tolerance",
        "2",
        "--lengths",
        f"1,{2**40}",
        "--out",
        tmp_path / "out",
        "--no-progress",
    ]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert "lengths must be at most n_query + n_reference = 1800" in err


# Output folders and interruptions (issue 11, items 1 and 8).


def test_a_folder_another_run_is_writing_is_refused_at_once(pair_files, tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    (out / ".skvprseq-running").touch()  # what a run writing there leaves while it works
    status, _, err = run(evaluate_args(pair_files, out, "--no-tune"), capsys)
    assert status == 1 and "another run is writing it" in err
    assert [p.name for p in out.iterdir()] == [".skvprseq-running"]


def test_an_unusable_output_folder_fails_before_any_work(pair_files, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr("skvprseq.evaluation.paper_protocol", lambda *a, **k: calls.append(1))
    file = pair_files / "query.npy"
    status, _, err = run(evaluate_args(pair_files, file / "inside", "--no-tune"), capsys)
    assert status == 1 and err.startswith("skvprseq evaluate: error:") and not calls


@pytest.mark.parametrize("when", ["protocol", pytest.param("figures", marks=pytest.mark.slow)])
def test_an_interrupted_run_exits_130_and_leaves_nothing(
    pair_files, tmp_path, capsys, monkeypatch, when
):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    target = "skvprseq.evaluation.paper_protocol" if when == "protocol" else "skvprseq.cli._figures"
    monkeypatch.setattr(target, interrupt)
    created, existing = tmp_path / "new", tmp_path / "empty"
    existing.mkdir()
    for out in (created, existing):
        status, _, err = run(evaluate_args(pair_files, out, "--no-tune", "--no-ablation"), capsys)
        assert status == 130 and "interrupted" in err
    assert not created.exists()
    assert existing.is_dir() and not any(existing.iterdir())


def test_out_of_memory_is_one_line(pair_files, tmp_path, capsys, monkeypatch):
    def exhaust(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr("skvprseq.evaluation.paper_protocol", exhaust)
    status, _, err = run(evaluate_args(pair_files, tmp_path / "out", "--no-tune"), capsys)
    assert status == 1 and err.count("\n") == 1 and "out of memory" in err
    assert not (tmp_path / "out").exists()


def test_default_folders_started_in_the_same_second_do_not_collide(tmp_path, monkeypatch):
    from skvprseq.cli import _Output

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("skvprseq.cli.time.strftime", lambda *a: "20260101-000000")
    with _Output(None, "demo") as first, _Output(None, "demo") as second:
        assert first.name == "skvprseq-demo-20260101-000000"
        assert second.name == "skvprseq-demo-20260101-000000-2"
    assert sorted(p.name for p in tmp_path.iterdir()) == [first.name, second.name]


def test_ctrl_c_while_starting_is_one_line(capsys, monkeypatch):
    import importlib.abc

    import skvprseq.__main__

    class Interrupting(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name == "skvprseq.cli":
                raise KeyboardInterrupt
            return None

    monkeypatch.delitem(sys.modules, "skvprseq.cli")
    monkeypatch.setattr(sys, "meta_path", [Interrupting(), *sys.meta_path])
    assert skvprseq.__main__.main(["--help"]) == 130
    assert capsys.readouterr().err == "skvprseq: interrupted while starting; nothing written\n"
