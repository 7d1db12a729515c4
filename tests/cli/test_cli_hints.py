"""Hints about the inputs' form: a ground truth that no length meets, with the tolerance to try,
and the --ref-scale that traverses of different frame counts suggest."""

import numpy as np
import pytest

from skvprseq.cli import main


def run(args, capsys):
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture(scope="module")
def shifted(tmp_path_factory):
    """A query one frame ahead of its reference, and a ground truth exact to the wrong frame."""
    folder = tmp_path_factory.mktemp("shifted")
    rng = np.random.default_rng(0)
    reference = np.cumsum(rng.standard_normal((301, 16)), axis=0).astype(np.float32)
    query = reference[1:] + 0.1 * rng.standard_normal((300, 16)).astype(np.float32)
    np.save(folder / "q.npy", query)
    np.save(folder / "r.npy", reference[:300])
    np.save(folder / "exact.npy", np.c_[np.arange(300), np.arange(300)])
    return folder


def sweep(folder, out, *truth):
    return [
        "sweep", "--query", folder / "q.npy", "--reference", folder / "r.npy", *truth,
        "--chunk-size", 30, "--lengths", "1,3,5", "--target-recall", 0.7, "--no-progress",
        "--out", out,
    ]  # fmt: skip


@pytest.mark.slow
def test_a_ground_truth_no_length_meets_gets_a_tolerance_to_try(shifted, tmp_path, capsys):
    status, out, _ = run(
        sweep(shifted, tmp_path / "a", "--ground-truth", shifted / "exact.npy"), capsys
    )
    assert status == 0
    recall = np.load(tmp_path / "a" / "sweep.npz")["recall"]
    assert not (recall >= 0.7).any()
    assert "hint: no chunk meets the target 0.7 at any length" in out
    assert "the ground truth gives 1.0 correct reference frames per matched query" in out
    assert "try --tolerance 2 instead of --ground-truth" in out
    status, out, _ = run(sweep(shifted, tmp_path / "b", "--tolerance", 0), capsys)
    assert "a match 1 frame away is wrong; try --tolerance 2" in out
    # With the tolerance the hint suggests, the chunks meet the target and no hint is given.
    status, out, _ = run(sweep(shifted, tmp_path / "c", "--tolerance", 2), capsys)
    assert status == 0 and "hint" not in out
    assert (np.load(tmp_path / "c" / "sweep.npz")["recall"] >= 0.7).all()


@pytest.mark.slow
def test_different_frame_counts_at_ref_scale_1_get_the_ratio(tmp_path, capsys):
    rng = np.random.default_rng(1)
    reference = np.cumsum(rng.standard_normal((400, 8)), axis=0).astype(np.float32)
    np.save(tmp_path / "r.npy", reference)
    np.save(tmp_path / "q.npy", reference[::2].copy())
    rows = np.arange(200)
    np.save(tmp_path / "gt.npy", np.c_[rows, 2 * rows])
    base = [
        "sweep", "--query", tmp_path / "q.npy", "--reference", tmp_path / "r.npy",
        "--ground-truth", tmp_path / "gt.npy", "--chunk-size", 20, "--lengths", "1,3",
        "--no-progress",
    ]  # fmt: skip
    status, out, _ = run([*base, "--out", tmp_path / "a"], capsys)
    assert status == 0
    assert "the query has 200 frames and the reference 400" in out
    assert "their counts suggest --ref-scale 2" in out
    for extra in (["--ref-scale", 2], ["--windows", "ground-truth"]):
        status, out, _ = run([*base, *extra, "--out", tmp_path / str(extra[1])], capsys)
        assert status == 0 and "hint" not in out
