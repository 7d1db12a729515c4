import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from numbers import Integral

import numpy as np
import pytest

from skvprseq import (
    OnlineLocalizer,
    SeqLengthModulator,
    aligned_windows,
    ground_truth_from_positions,
    ground_truth_from_tolerance,
    make_chunks,
    resample_by_distance,
)
from skvprseq._compat import generate_invalid_param_val, generate_valid_param
from skvprseq.cli import FIGURES, build_parser, main
from skvprseq.cli._options import COMMANDS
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
        # Raised by scikit-learn's validate_params on the library's behalf: an input error.
        (
            ["--windows", "ground-truth", "--chunk-size", "2", "--ref-scale", "0.1"],
            # (named as paper_protocol's: scikit-learn renames a nested function's errors)
            "The 'reference_size' parameter of paper_protocol",
        ),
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
    if message is None:  # argparse's own usage error, also one line
        status, _, err = run(args, capsys)
        assert status == 2 and err.count("\n") == 1
        assert err.startswith("skvprseq evaluate: error: argument --target-recall: expected a")
        assert "float in the range (0.0, 1.0], got '1.5' (see skvprseq evaluate --help)" in err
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
    for command in COMMANDS:
        assert command in result.stdout


def test_the_package_docstring_names_every_command():
    import skvprseq.cli

    for command in COMMANDS:
        assert re.search(rf"\b{command}\b", skvprseq.cli.__doc__), command


# Too few demo frames, unbounded lengths.


def test_demo_with_too_few_frames_names_the_frames(tmp_path, capsys):
    status, _, err = run(["demo", "--frames", 10, "--out", tmp_path / "out"], capsys)
    assert status == 1 and err.count("\n") == 1
    assert "--frames 10: 10 query frames are too few for the train/validation/test split" in err
    status, _, err = run(
        ["demo", "--frames", 50, "--chunk-size", 75, "--out", tmp_path / "out"], capsys
    )
    assert status == 1 and "--frames 50 is too few for windows of --chunk-size 75 frames" in err
    assert not (tmp_path / "out").exists()


def test_lengths_beyond_the_traverses_are_one_line(pair_files, tmp_path, capsys):
    args = [
        "sweep",
        "--query",
        pair_files / "query.npy",
        "--reference",
        pair_files / "reference.npy",
        "--tolerance",
        "2",
        "--lengths",
        "1,5000",
        "--out",
        tmp_path / "out",
        "--no-progress",
    ]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert "lengths must be at most n_query + n_reference = 1800" in err
    # Beyond any traverse, refused before anything is read.
    args[args.index("--lengths") + 1] = f"1,{2**40}"
    status, _, err = run(args, capsys)
    assert status == 2 and err.count("\n") == 1
    assert (
        "argument --lengths: expected comma-separated values such as 1,3,5, each an int in the "
        "range [1, 2147483647]"
    ) in err


# Output folders and interruptions.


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

    target = {
        "protocol": "skvprseq.evaluation.paper_protocol",
        "figures": "skvprseq.cli._commands._figures",
    }[when]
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
    from skvprseq.cli._output import OutputFolder

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("skvprseq.cli._output.time.strftime", lambda *a: "20260101-000000")
    with OutputFolder(None, "demo") as first, OutputFolder(None, "demo") as second:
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


# Every option declared once, one-line errors that tell how to see more.


def test_every_option_is_declared_once_and_reads_the_same_everywhere():
    from skvprseq.cli._options import GROUPS

    flags = [flag for group in GROUPS for option in group.options for flag in option.flags]
    assert len(flags) == len(set(flags))
    parser = build_parser()
    (commands,) = [a for a in parser._actions if a.dest == "command"]
    seen = {}
    for name, subparser in commands.choices.items():
        for action in subparser._actions:
            for flag in action.option_strings:
                # The default --out folder is named after the command.
                text = action.help.replace(f"skvprseq-{name}-", "skvprseq-{command}-")
                described = (text, action.default, action.type, action.choices)
                assert seen.setdefault(flag, described) == described, (name, flag)
    shared = {"--ref-scale", "--metric", "--out", "--no-progress", "--debug"}
    for name, subparser in commands.choices.items():
        expected = shared | ({"--radius", "--query-positions"} if name != "demo" else set())
        if name == "benchmark":  # each pair of its file has its own matching options
            expected = {"--out", "--no-progress", "--debug", "--n-jobs"}
        assert expected <= set(subparser._option_string_actions), name


def option_type(command, flag):
    (commands,) = [a for a in build_parser()._actions if a.dest == "command"]
    return commands.choices[command]._option_string_actions[flag].type


@pytest.mark.parametrize(
    "command, flag, parameter",
    [
        ("evaluate", "--target-recall", (SeqLengthModulator, "target_recall")),
        ("evaluate", "--coverage", (SeqLengthModulator, "coverage")),
        ("evaluate", "--confidence", (SeqLengthModulator, "confidence_level")),
        ("sweep", "--ref-scale", (make_chunks, "ref_scale")),
        ("sweep", "--chunk-size", (make_chunks, "size")),
        ("sweep", "--step", (make_chunks, "step")),
        ("sweep", "--radius", (ground_truth_from_positions, "radius")),
        ("sweep", "--tolerance", (ground_truth_from_tolerance, "tolerance")),
        ("localize", "--exclusion", (OnlineLocalizer, "exclusion")),
        ("sweep", "--resample", (resample_by_distance, "spacing")),
        ("localize", "--length", (OnlineLocalizer, "length")),
        ("localize", "--window", (aligned_windows, "size")),
        ("demo", "--frames", (make_traverse_pair, "n_frames")),
        ("demo", "--features", (make_traverse_pair, "n_features")),
    ],
)
def test_option_types_are_the_parameters_constraints(command, flag, parameter):
    # One rule, written once: the option refuses what the parameter refuses, in its words.
    owner, name = parameter
    constraints = getattr(owner, "_parameter_constraints", None)
    if constraints is None:
        constraints = owner._skl_parameter_constraints
    (constraint,) = [c for c in constraints[name] if c is not None]
    parse = option_type(command, flag)
    valid, invalid = generate_valid_param(constraint), generate_invalid_param_val(constraint)
    assert parse(str(valid)) == valid
    # A count the function leaves unbounded is capped on the command line (LARGEST_COUNT).
    if constraint.type is Integral:
        expected = f"expected an int in the range [{constraint.left}, "
    else:
        expected = f"expected {constraint}, got"
    with pytest.raises(argparse.ArgumentTypeError, match=re.escape(expected)):
        parse(str(invalid))
    for text in ("nan", "inf", "True", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)


@pytest.mark.slow
@pytest.mark.parametrize("command", ["", "demo", "evaluate", "sweep", "localize"])
def test_help_shows_percent_signs_as_typed(command):
    args = [sys.executable, "-m", "skvprseq", *([command] if command else []), "--help"]
    result = subprocess.run(args, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "%%" not in result.stdout and "%(" not in result.stdout
    if command == "evaluate":
        assert "calibrate on the first 50 % of the route (30 % train, 20 %" in result.stdout


def test_an_input_error_tells_how_to_see_its_traceback(pair_files, tmp_path, capsys, monkeypatch):
    args = evaluate_args(pair_files, tmp_path / "out")
    args[args.index("--query") + 1] = tmp_path / "missing.npy"
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert err.endswith("(--debug or SKVPRSEQ_DEBUG=1 shows the traceback)\n")
    with pytest.raises(FileNotFoundError, match=r"missing\.npy"):
        main([str(a) for a in [*args, "--debug"]])
    monkeypatch.setenv("SKVPRSEQ_DEBUG", "1")
    with pytest.raises(FileNotFoundError, match=r"missing\.npy"):
        main([str(a) for a in args])
    monkeypatch.setenv("SKVPRSEQ_DEBUG", "0")
    assert run(args, capsys)[0] == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "bug, error",
    [
        (lambda *args, **kwargs: {}["ours"], KeyError),  # a row looked up under a wrong name
        (lambda *args, **kwargs: np.add("a", 1), TypeError),  # raised inside numpy
        (lambda *args, **kwargs: None.rows, AttributeError),
    ],
)
def test_an_unexpected_exception_is_not_dressed_up_as_an_input_error(
    pair_files, tmp_path, capsys, monkeypatch, bug, error
):
    monkeypatch.setattr("skvprseq.evaluation.paper_protocol", bug)
    with pytest.raises(error):
        main([str(a) for a in evaluate_args(pair_files, tmp_path / "out")])
    err = capsys.readouterr().err
    assert err.startswith("skvprseq evaluate: unexpected ") and err.count("\n") == 1
    assert ", a bug in skvprseq: please report it with the traceback below" in err
    assert "error:" not in err
    assert not (tmp_path / "out").exists()


def test_the_library_checks_are_input_errors():
    from skvprseq import make_chunks
    from skvprseq.cli._main import is_input_error

    with pytest.raises(ValueError) as raised:
        make_chunks(10, size=20)
    assert is_input_error(raised.value)
    with pytest.raises(ValueError) as raised:
        int("x")
    assert not is_input_error(raised.value)
    assert is_input_error(FileNotFoundError("x")) and not is_input_error(ZeroDivisionError())


@pytest.mark.parametrize("command", ["sweep", "evaluate"])
def test_position_files_must_count_the_frames(pair_files, tmp_path, capsys, command):
    xy = np.c_[np.arange(900.0), np.zeros(900)]
    np.savetxt(tmp_path / "query.csv", xy[:899], delimiter=",", header="x,y", comments="")
    np.savetxt(tmp_path / "reference.csv", xy, delimiter=",", header="x,y", comments="")
    args = [command, "--query", pair_files / "query.npy", "--reference"]
    args += [pair_files / "reference.npy", "--query-positions", tmp_path / "query.csv"]
    args += ["--reference-positions", tmp_path / "reference.csv", "--radius", 3]
    args += ["--target-recall", 0.7, "--out", tmp_path / "out"]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1
    assert "the position files give 899 query and 900 reference positions, but the " in err
    assert "traverses have 900 and 900 frames" in err


@pytest.mark.parametrize("command", ["sweep", "evaluate"])
def test_a_radius_that_makes_every_pair_correct_is_refused_as_a_tolerance_is(
    pair_files, tmp_path, capsys, command
):
    xy = np.c_[np.arange(900.0), np.zeros(900)]
    np.savetxt(tmp_path / "xy.csv", xy, delimiter=",", header="x,y", comments="")
    args = [command, "--query", pair_files / "query.npy", "--reference"]
    args += [pair_files / "reference.npy", "--query-positions", tmp_path / "xy.csv"]
    args += ["--reference-positions", tmp_path / "xy.csv", "--radius", 100000]
    args += ["--target-recall", 0.7, "--out", tmp_path / "out"]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1, err
    assert (
        f"skvprseq {command}: error: --radius 100000 reaches every reference position from "
        "every query position: every reference would match every query" in err
    )
    assert not (tmp_path / "out").exists()


# Termination signals, stale markers, huge numbers, output folders.

# A run of evaluate whose protocol writes a partial file in the output folder, says so, and
# then works until a signal stops it.
SLOW_RUN = """
import pathlib, sys, time
import skvprseq.evaluation
from skvprseq.cli import main

out = pathlib.Path(sys.argv[1])

def slow_protocol(*args, **kwargs):
    (out / "partial.txt").write_text("half a report")
    time.sleep(120)

skvprseq.evaluation.paper_protocol = slow_protocol
sys.exit(main(sys.argv[2:]))
"""


def start_slow_run(pair_files, out):
    """A slow evaluate writing to ``out``, once it has written its partial file."""
    args = [str(a) for a in evaluate_args(pair_files, out, "--no-tune")]
    process = subprocess.Popen(
        [sys.executable, "-c", SLOW_RUN, str(out), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not (out / "partial.txt").exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the run never started its work"
        time.sleep(0.1)
    return process


@pytest.mark.slow
@pytest.mark.parametrize("name, status", [("SIGTERM", 143), ("SIGHUP", 129)])
def test_sigterm_and_sighup_leave_nothing_and_exit_128_plus_the_signal(
    pair_files, tmp_path, name, status
):
    out = tmp_path / "new" / "parents" / "out"
    process = start_slow_run(pair_files, out)
    process.send_signal(getattr(signal, name))
    _, err = process.communicate(timeout=60)
    assert process.returncode == status, err
    assert err.endswith(f"skvprseq evaluate: terminated ({name}); nothing written\n")
    assert list(tmp_path.iterdir()) == []  # the folder and the parents it created


@pytest.mark.slow
def test_a_stale_marker_is_taken_over_and_a_live_one_refused(pair_files, tmp_path, capsys):
    out = tmp_path / "out"
    killed = start_slow_run(pair_files, out)
    killed.kill()  # SIGKILL: no handler runs, the marker and the partial file stay
    killed.communicate(timeout=60)
    marker = (out / ".skvprseq-running").read_text()
    assert marker.split() == [str(killed.pid), socket.gethostname()]
    args = ["sweep", "--query", pair_files / "query.npy", "--reference"]
    args += [pair_files / "reference.npy", "--tolerance", 2, "--out", out, "--no-progress"]
    status, _, err = run(args, capsys)
    assert status == 0, err
    assert f"taking over {out} from process {killed.pid}, which is gone" in err
    written = ["precision_recall.png", "recall_sweep.png", "sweep.npz", "vpr_metrics.json"]
    assert sorted(p.name for p in out.iterdir()) == written
    # A marker whose process lives is another run's: refused.
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / ".skvprseq-running").write_text(f"{os.getpid()}\n{socket.gethostname()}\n")
    status, _, err = run([*args[:-3], "--out", busy], capsys)
    assert status == 1 and err.count("\n") == 1
    assert f"another run (process {os.getpid()}) is writing it" in err
    assert [p.name for p in busy.iterdir()] == [".skvprseq-running"]


def test_the_marker_records_the_running_process(tmp_path):
    from skvprseq.cli._output import OutputFolder

    with OutputFolder(tmp_path / "out", "sweep") as out:
        owner = (out / ".skvprseq-running").read_text().split()
        assert owner == [str(os.getpid()), socket.gethostname()]
    assert list(out.iterdir()) == []


HUGE = "1" + "0" * 30


@pytest.mark.parametrize(
    "command, change, status, message",
    [
        (
            "sweep",
            ["--tolerance", HUGE],
            2,
            "argument --tolerance: expected an int in the range [0,",
        ),
        ("sweep", ["--tolerance", "1e30"], 2, "argument --tolerance: expected an int"),
        ("sweep", ["--tolerance", 900], 1, "--tolerance 900 is not below the 900 frames"),
        ("sweep", ["--n-jobs", 1000000], 2, "argument --n-jobs: expected -1 (every core) or"),
        ("sweep", ["--ref-scale", "inf"], 2, "argument --ref-scale: expected a finite float"),
        (
            "demo",
            ["--features", "1e30"],
            2,
            "argument --features: expected an int in the range [64,",
        ),
        ("demo", ["--features", HUGE], 2, "argument --features: expected an int in the range [64,"),
        ("demo", ["--frames", 10**12], 2, "argument --frames: expected an int in the range [2,"),
        ("demo", ["--frames", 2 * 10**9], 1, "GiB for its two float32 traverses, more than"),
        (
            "demo",
            ["--pair-seed", 2**32],
            2,
            "argument --pair-seed: expected an int in the range [0,",
        ),
        (
            "localize",
            ["--length", "1e30"],
            2,
            "argument --length: expected an int in the range [1,",
        ),
        ("localize", ["--length", 10**7], 1, "--length 10000000 is longer than the query"),
        ("localize", ["--exclusion", HUGE], 2, "argument --exclusion: expected an int"),
    ],
)
def test_huge_numbers_are_one_named_line_at_once(
    pair_files, tmp_path, capsys, command, change, status, message
):
    args = [command, *change, "--out", tmp_path / "out"]
    if command != "demo":
        args += ["--query", pair_files / "query.npy", "--reference", pair_files / "reference.npy"]
    if command == "sweep" and "--tolerance" not in change:
        args += ["--tolerance", 2]
    if command == "localize":
        args += ["--window", 20] + (["--length", 3] if "--length" not in change else [])
    began = time.perf_counter()
    result, _, err = run(args, capsys)
    assert time.perf_counter() - began < 30
    assert result == status and err.count("\n") == 1, err
    assert err.startswith(f"skvprseq {command}: error: ") and message in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "command, change, fix",
    [
        # 500 query frames at 2 reference frames each: the reference's 900 hold 450.
        ("sweep", ["--chunk-size", 500, "--ref-scale", 2], "give a --chunk-size of at most 450"),
        ("evaluate", ["--chunk-size", 75, "--ref-scale", 13], "give a --chunk-size of at most 69"),
        (
            "sweep",
            ["--chunk-size", 5, "--ref-scale", 1000],
            "not even one query frame's window fits: give a smaller --ref-scale",
        ),
    ],
)
def test_a_window_too_long_for_the_reference_names_the_option_to_change(
    pair_files, tmp_path, capsys, command, change, fix
):
    args = [command, *change, "--tolerance", 2, "--out", tmp_path / "out"]
    args += ["--query", pair_files / "query.npy", "--reference", pair_files / "reference.npy"]
    if command == "evaluate":
        args += ["--target-recall", 0.7]
    status, _, err = run(args, capsys)
    assert status == 1 and err.count("\n") == 1, err
    assert "reference frames per window, more than the reference traverse's 900" in err
    assert f"; {fix} (" in err and "size" not in err.replace("--chunk-size", "")
    assert not (tmp_path / "out").exists()


def test_a_failed_run_removes_the_parents_it_created(pair_files, tmp_path, capsys):
    out = tmp_path / "made" / "for" / "this" / "run"
    args = evaluate_args(pair_files, out)
    args[args.index("--query") + 1] = tmp_path / "missing.npy"
    status, _, err = run(args, capsys)
    assert status == 1 and "missing.npy" in err
    assert list(tmp_path.iterdir()) == []
    # Parents that were there before stay, with what they hold.
    (tmp_path / "kept").mkdir()
    (tmp_path / "kept" / "notes.txt").write_text("mine")
    status, _, _ = run([*args[:-3], "--out", tmp_path / "kept" / "new" / "out"], capsys)
    assert status == 1
    assert [p.name for p in (tmp_path / "kept").iterdir()] == ["notes.txt"]


def test_out_naming_a_file_says_so(pair_files, tmp_path, capsys):
    file = tmp_path / "report.txt"
    file.write_text("mine")
    status, _, err = run(evaluate_args(pair_files, file), capsys)
    assert status == 1 and err.count("\n") == 1
    assert f"--out {file} is a file, not a folder; choose another --out" in err
    assert file.read_text() == "mine"


# Short routes and the coverage promise.


@pytest.fixture(scope="module")
def short_pair(tmp_path_factory):
    """A 200-frame pair: 26 chunks of 75 frames, 13 of them to calibrate on."""
    folder = tmp_path_factory.mktemp("short")
    pair = make_traverse_pair(n_frames=200, n_features=64, random_state=0)
    np.save(folder / "query.npy", pair.query)
    np.save(folder / "reference.npy", pair.reference)
    return folder


@pytest.mark.slow
@pytest.mark.parametrize(
    "extra",
    [
        ["--coverage", "0.8", "--confidence", "0.9"],
        ["--coverage", "0.7", "--confidence", "0.5", "--windows", "ground-truth"],
    ],
)
def test_a_200_frame_route_runs_with_notes_instead_of_errors(short_pair, tmp_path, capsys, extra):
    out = tmp_path / "out"
    args = [
        "evaluate",
        "--query",
        short_pair / "query.npy",
        "--reference",
        short_pair / "reference.npy",
        "--tolerance",
        "2",
        "--target-recall",
        "0.8",
        # The paper's chunks, given: without them a short route's chunks are chosen.
        "--chunk-size",
        "75",
        "--out",
        out,
        "--no-progress",
        *extra,
    ]
    status, text, err = run(args, capsys)
    assert status == 0, err
    coverage, level = extra[1], extra[3]
    assert "Not tuned: 13 calibration chunks leave fewer than 20 training chunks" in text
    assert "tuning needs at least 60 calibration chunks" in text
    assert "Ours (calibrated) not fitted: 13 calibration chunks" in text
    assert (
        f"No coverage promise at confidence {level}: the 13 calibration chunks hold about 0.9 "
        "independent windows in 1 stretch, and a promise needs at least 8 windows in 4 "
        "stretches (120 calibration chunks: 107 more)"
    ) in text
    report = json.loads((out / "report.json").read_text())
    assert report["split_sizes"] == {"train": 7, "valid": 6, "test": 13}
    names = [row["name"] for row in report["rows"]]
    assert names[-2:] == ["Fixed (calibrated)", "Adaptive (calibrated)"]
    summary = report["coverage"]
    assert (summary["asked"], summary["confidence_level"]) == (float(coverage), float(level))
    assert summary["block_size"] == 15 and summary["calibration_chunks"] == 13
    for found in summary["methods"].values():
        assert found["forward"] is None and not found["promised"]
    assert set(FIGURES) <= {p.name for p in out.iterdir()}


@pytest.mark.parametrize("value", ["1", "0", "high"])
def test_confidence_is_a_level_in_the_open_unit_interval(pair_files, tmp_path, capsys, value):
    args = evaluate_args(pair_files, tmp_path / "out", "--coverage", "0.8", "--confidence", value)
    status, _, err = run(args, capsys)
    assert status == 2 and err.count("\n") == 1
    assert f"argument --confidence: expected a float in the range (0.0, 1.0), got '{value}'" in err


@pytest.mark.slow
def test_a_warning_raised_in_several_places_is_printed_once(tmp_path, capsys):
    rng = np.random.default_rng(0)
    reference = np.cumsum(rng.standard_normal((400, 16)), axis=0).astype(np.float32)
    query = reference + 0.3 * rng.standard_normal(reference.shape).astype(np.float32)
    reference[:5] = 0  # blank frames, which the choice of matching and the sweep both meet
    np.save(tmp_path / "q.npy", query)
    np.save(tmp_path / "r.npy", reference)
    status, _, err = run(
        [
            "evaluate",
            "--query",
            tmp_path / "q.npy",
            "--reference",
            tmp_path / "r.npy",
            "--tolerance",
            2,
            "--target-recall",
            0.7,
            "--no-tune",
            "--no-ablation",
            "--lengths",
            "1,3",
            "--no-progress",
            "--out",
            tmp_path / "out",
        ],
        capsys,
    )
    assert status == 0, err
    assert err.count("5 reference frames are constant (blank): 0, 1, 2, 3, 4") == 1
