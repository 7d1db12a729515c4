import json
import os
import pickle
import time
from pathlib import Path

import joblib
import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.neighbors import KNeighborsRegressor

from skvprseq import (
    FixedSeqLength,
    OnlineLocalizer,
    QueryAdaptiveLength,
    SeqLengthModulator,
    load_length_rule,
    load_localizer,
    paper_pipeline,
    save_length_rule,
)

pytest.importorskip("safetensors")


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(0)
    windows = rng.standard_normal((90, 12, 16)).astype(np.float32)
    windows[:, :, :4] *= np.linspace(0.2, 3, 90)[:, None, None]
    Y = np.sort(rng.random((90, 11)), axis=1)
    model = paper_pipeline(
        select__alpha=0.0,
        regress__hidden_layer_sizes=(16, 8),
        regress__max_epochs=10,
        regress__random_state=0,
    )
    modulator = SeqLengthModulator(model, target_recall=0.6).fit(windows, Y)
    return modulator, windows, Y


def _same_predictions(a, b, windows):
    np.testing.assert_array_equal(a.estimator_.predict(windows), b.estimator_.predict(windows))
    np.testing.assert_array_equal(a.predict(windows), b.predict(windows))


def test_clone_refits_to_identical_predictions(fitted):
    modulator, windows, Y = fitted
    again = clone(modulator)
    assert not hasattr(again, "estimator_")
    _same_predictions(modulator, again.fit(windows, Y), windows)


def test_pickle_and_joblib_round_trips(fitted, tmp_path):
    modulator, windows, _ = fitted
    _same_predictions(modulator, pickle.loads(pickle.dumps(modulator)), windows)
    joblib.dump(modulator, tmp_path / "modulator.joblib")
    _same_predictions(modulator, joblib.load(tmp_path / "modulator.joblib"), windows)


def test_save_and_load_without_pickle(fitted, tmp_path):
    modulator, windows, Y = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    names = sorted(path.name for path in directory.iterdir())
    assert names == [
        "modulator.estimator_.regress.nets_.0.history.json",
        "modulator.estimator_.regress.nets_.0.safetensors",
        "modulator.json",
        "state.npz",
    ]
    manifest = json.loads((directory / "modulator.json").read_text())
    assert (manifest["format"], manifest["version"]) == ("skvprseq-modulator", 2)
    assert sorted(manifest["files"]) == [names[0], names[1], names[3]]
    with np.load(directory / "state.npz", allow_pickle=False) as arrays:
        scores = arrays["modulator.estimator_.select.scores_"]
        np.testing.assert_array_equal(scores, modulator.estimator_["select"].scores_)
        np.testing.assert_array_equal(
            arrays["modulator.estimator_.scale.scale_"], modulator.estimator_["scale"].scale_
        )
    loaded = load_length_rule(directory)
    _same_predictions(modulator, loaded, windows)
    assert loaded.score(windows, Y) == modulator.score(windows, Y)
    assert loaded.get_params()["estimator__regress__hidden_layer_sizes"] == (16, 8)
    assert repr(loaded) == repr(modulator)
    np.testing.assert_array_equal(
        loaded.estimator_["select"].get_support(), modulator.estimator_["select"].get_support()
    )
    regress, saved = loaded.estimator_["regress"], modulator.estimator_["regress"]
    assert (regress.target_mean_, regress.target_scale_) == (
        saved.target_mean_,
        saved.target_scale_,
    )
    assert len(regress.net_.history) == len(saved.net_.history) == saved.n_iter_


def test_save_and_load_default_and_fixed(tmp_path):
    rng = np.random.default_rng(1)
    windows = rng.standard_normal((40, 6, 5))
    Y = np.sort(rng.random((40, 11)), axis=1)
    fixed = FixedSeqLength(target_recall=0.4).fit(windows, Y)
    loaded = load_length_rule(save_length_rule(fixed, tmp_path / "fixed"))
    assert loaded.length_ == fixed.length_ and isinstance(loaded, FixedSeqLength)
    np.testing.assert_array_equal(loaded.lengths_, fixed.lengths_)
    with pytest.warns(UserWarning, match="no feature has an AMI score above alpha"):
        default = SeqLengthModulator(target_recall=0.4).fit(windows, Y)
    loaded = load_length_rule(save_length_rule(default, tmp_path / "default"))
    assert loaded.estimator is None
    _same_predictions(default, loaded, windows)


def test_feature_names_are_stored_as_strings(fitted, tmp_path):
    modulator, _, _ = fitted
    copy = pickle.loads(pickle.dumps(modulator))
    names = np.array([f"f{j}" for j in range(16)], dtype=object)
    copy.estimator_["select"].feature_names_in_ = names
    loaded = load_length_rule(save_length_rule(copy, tmp_path / "named"))
    restored = loaded.estimator_["select"].feature_names_in_
    assert restored.dtype == object and restored.tolist() == names.tolist()


def test_unsupported_and_unfitted_models(tmp_path):
    X = np.arange(10.0)[:, None]
    Y = np.sort(np.random.default_rng(0).random((10, 11)), axis=1)
    knn = SeqLengthModulator(KNeighborsRegressor(n_neighbors=1)).fit(X, Y)
    with pytest.raises(TypeError, match=r"got a KNeighborsRegressor at 'modulator\.estimator'"):
        save_length_rule(knn, tmp_path / "knn")
    with pytest.raises(NotFittedError):
        save_length_rule(SeqLengthModulator(), tmp_path / "unfitted")
    with pytest.raises(
        TypeError,
        match=r"The 'rule' parameter of save_length_rule must be an instance of "
        r"'skvprseq\.model\._modulation\.SeqLengthModulator', an instance of "
        r"'skvprseq\.model\._modulation\.FixedSeqLength' or an instance of "
        r"'skvprseq\.model\._adaptive\.QueryAdaptiveLength'\. Got Pipeline",
    ):
        save_length_rule(paper_pipeline(), tmp_path / "pipeline")


def test_load_rejects_foreign_files(tmp_path):
    fixed = FixedSeqLength().fit([0, 0], np.full((2, 11), 0.7))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    manifest = json.loads((directory / "modulator.json").read_text())
    manifest["estimator"]["class"] = "os.system"
    (directory / "modulator.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"unknown estimator class .os.system."):
        load_length_rule(directory)
    manifest["format"] = "something-else"
    (directory / "modulator.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="is not a skvprseq-modulator version 1 or 2 manifest"):
        load_length_rule(directory)
    with pytest.raises(FileNotFoundError, match="not a directory from save_length_rule"):
        load_length_rule(tmp_path / "missing")


def test_an_existing_directory_is_not_overwritten_unless_asked(tmp_path):
    fixed = FixedSeqLength(target_recall=0.5).fit([0, 0], np.full((2, 11), 0.6))
    folder = tmp_path / "model"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not an empty directory"):
        save_length_rule(fixed, folder)
    assert [p.name for p in folder.iterdir()] == ["notes.txt"]
    save_length_rule(fixed, tmp_path / "saved")
    with pytest.raises(FileExistsError):
        save_length_rule(fixed, tmp_path / "saved")
    assert (
        load_length_rule(save_length_rule(fixed, tmp_path / "saved", overwrite=True)).length_ == 1
    )
    assert (folder / "notes.txt").read_text() == "mine"


# Saving onto a file names the file.


def test_saving_onto_a_file_names_it(tmp_path):
    fixed = FixedSeqLength(target_recall=0.5).fit([0, 0], np.full((2, 11), 0.6))
    path = tmp_path / "model.json"
    path.write_text("{}")
    for overwrite in (False, True):
        with pytest.raises(FileExistsError, match=f"{path} is a file: save_length_rule writes a"):
            save_length_rule(fixed, path, overwrite=overwrite)
    assert path.read_text() == "{}"


def test_query_adaptive_length_and_its_calibration_dict_round_trip(tmp_path):
    from skvprseq import save_localizer

    rng = np.random.default_rng(2)
    confidence = rng.random((6, 5, 11)).astype(np.float32)
    adaptive = QueryAdaptiveLength(target_recall=0.5).fit(confidence, confidence > 0.4)
    reference = np.ones((21, 3))  # holds sequences of the 21 frames of the grid
    directory = save_localizer(OnlineLocalizer(reference, selector=adaptive), tmp_path / "qal")
    manifest = json.loads((directory / "localizer.json").read_text())
    assert manifest["estimator"]["class"] == "QueryAdaptiveLength"
    assert set(manifest["estimator"]["mappings"]["calibration_"]) == set(adaptive.calibration_)
    loaded = load_localizer(directory, reference).selector
    assert loaded.threshold_ == adaptive.threshold_
    for key, value in adaptive.calibration_.items():
        assert type(loaded.calibration_[key]) is type(value)
        np.testing.assert_array_equal(loaded.calibration_[key], value)
    np.testing.assert_array_equal(loaded.predict(confidence), adaptive.predict(confidence))


def test_manifests_without_mappings_still_load(tmp_path):
    # Files written before fitted dicts were stored have no "mappings" entries.
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    manifest = json.loads((directory / "modulator.json").read_text())
    del manifest["estimator"]["mappings"]
    (directory / "modulator.json").write_text(json.dumps(manifest))
    assert load_length_rule(directory).length_ == 5


# Saves are atomic and never follow links; loads trust nothing.


def _manifest(directory):
    return json.loads((directory / "modulator.json").read_text())


def _rewrite(directory, manifest):
    (directory / "modulator.json").write_text(json.dumps(manifest))


def test_an_interrupted_overwrite_leaves_the_earlier_save(fitted, tmp_path, monkeypatch):
    modulator, windows, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    before = sorted(p.name for p in tmp_path.iterdir())
    fixed = FixedSeqLength(target_recall=0.5).fit([0, 0], np.full((2, 11), 0.6))

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("skvprseq._store.np.savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_length_rule(fixed, directory, overwrite=True)
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no staging folder left
    _same_predictions(modulator, load_length_rule(directory), windows)
    assert load_length_rule(save_length_rule(fixed, directory, overwrite=True)).length_ == 1


def test_saves_never_follow_links_nor_replace_foreign_files(fitted, tmp_path):
    modulator, _, _ = fitted
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    link = tmp_path / "link"
    link.symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(FileExistsError, match="symbolic link"):
        save_length_rule(modulator, link, overwrite=True)
    assert not any(elsewhere.iterdir())
    # A link planted inside an earlier save, pointing outside it.
    directory = save_length_rule(modulator, tmp_path / "model")
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me")
    (directory / "state.npz").unlink()
    (directory / "state.npz").symlink_to(outside)
    with pytest.raises(FileExistsError, match=r"state.npz, which is not part of an earlier save"):
        save_length_rule(modulator, directory, overwrite=True)
    assert outside.read_text() == "keep me"
    # overwrite=True replaces a save, not a folder of the user's.
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "modulator.json").write_text("{}")
    (folder / "thesis.tex").write_text("years of work")
    with pytest.raises(FileExistsError, match=r"modulator.json lists no files of its save"):
        save_length_rule(modulator, folder, overwrite=True)
    assert (folder / "thesis.tex").read_text() == "years of work"


@pytest.mark.parametrize("name", ["/etc/passwd", "../outside.safetensors", "sub/dir.safetensors"])
def test_file_names_in_a_manifest_stay_inside_the_folder(fitted, tmp_path, name):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    (tmp_path / "outside.safetensors").write_bytes(b"")
    manifest = _manifest(directory)
    regressor = manifest["estimator"]["children"]["estimator_"]["steps"][3][1]
    regressor["fitted"]["nets_"][0][0] = name
    _rewrite(directory, manifest)
    with pytest.raises(
        ValueError, match=r"modulator.json: .*must be a file name inside the folder"
    ):
        load_length_rule(directory)


def test_a_fifo_in_a_save_is_refused_not_read(fitted, tmp_path):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    (directory / "state.npz").unlink()
    os.mkfifo(directory / "state.npz")  # reading it would block forever
    with pytest.raises(ValueError, match=r"state.npz .the arrays. is not a regular file"):
        load_length_rule(directory)


def test_layer_sizes_are_checked_against_the_weights_before_allocation(fitted, tmp_path):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    manifest = _manifest(directory)
    regressor = manifest["estimator"]["children"]["estimator_"]["steps"][3][1]
    regressor["params"]["hidden_layer_sizes"] = [100_000, 100_000]  # ~40 GB if built
    _rewrite(directory, manifest)
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"holds tensors .* but the saved layer sizes"):
        load_length_rule(directory)
    assert time.perf_counter() - start < 5


@pytest.mark.parametrize(
    ("tamper", "match"),
    [
        (lambda m: "{not json", "is not a valid manifest"),
        (lambda m: json.dumps(m)[:-40], "is not a valid manifest"),
        (lambda m: "[1, 2]", "not a JSON object"),
        (lambda m: json.dumps({**m, "estimator": {"class": "FixedSeqLength"}}), "must be a JSON"),
        (
            lambda m: json.dumps(m).replace('"target_recall": 0.6', '"target_recall": 7'),
            "'target_recall' parameter",
        ),
        (lambda m: json.dumps(m).replace('"lengths_"', '"missing_"'), "cannot load"),
    ],
)
def test_a_tampered_manifest_names_the_file(fitted, tmp_path, tamper, match):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    (directory / "modulator.json").write_text(tamper(_manifest(directory)))
    with pytest.raises(ValueError, match=match) as caught:
        load_length_rule(directory)
    assert "modulator.json" in str(caught.value)


def test_tampered_arrays_fail_at_load(fitted, tmp_path):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    with np.load(directory / "state.npz") as arrays:
        contents = {key: arrays[key] for key in arrays.files}
    key = next(k for k in contents if k.endswith("scale.mean_"))
    contents[key] = contents[key][:-1]  # one feature short
    np.savez(directory / "state.npz", **contents)
    with pytest.raises(ValueError, match=r"modulator.json: cannot load the saved model"):
        load_length_rule(directory)
    (directory / "state.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"modulator.json: .*state.npz as a .npz file"):
        load_length_rule(directory)


# One pair saves and loads each of the three length rules; each class
# exports and restores its own state; version 1 saves still load.

VERSION_1 = Path(__file__).parent / "data" / "version1"


def _rules():
    rng = np.random.default_rng(4)
    Y = np.sort(rng.random((30, 11)), axis=1)
    confidence = rng.random((6, 5, 11))
    return {
        "fixed": (FixedSeqLength(target_recall=0.4).fit(np.zeros((30, 1)), Y), np.zeros((7, 1))),
        "fixed, coverage": (
            FixedSeqLength(target_recall=0.4, coverage=0.5).fit(np.zeros((30, 1)), Y),
            np.zeros((3, 1)),
        ),
        "adaptive": (
            QueryAdaptiveLength(target_recall=0.5).fit(confidence, confidence > 0.5),
            confidence,
        ),
        "adaptive, coverage": (
            QueryAdaptiveLength(coverage=0.6, block_size=2).fit(confidence, confidence > 0.3),
            confidence,
        ),
        "adaptive, given": (
            QueryAdaptiveLength(0.3, evidence="sum").fit(confidence, confidence > 0.5),
            confidence,
        ),
    }


@pytest.mark.parametrize("name", list(_rules()))
def test_every_length_rule_round_trips_through_one_pair(tmp_path, name):
    rule, X = _rules()[name]
    loaded = load_length_rule(save_length_rule(rule, tmp_path / "rule"))
    assert type(loaded) is type(rule) and repr(loaded) == repr(rule)
    np.testing.assert_array_equal(loaded.predict(X), rule.predict(X))
    np.testing.assert_array_equal(loaded.lengths_, rule.lengths_)
    assert_same_coverage(loaded.coverage_, rule.coverage_)


def assert_same_coverage(loaded, saved):
    """The coverage_ record of a rule, field by field (None without coverage)."""
    if saved is None:
        assert loaded is None
        return
    assert set(loaded) == set(saved)
    for key, value in saved.items():
        np.testing.assert_array_equal(loaded[key], value, err_msg=key)


def test_a_modulator_with_coverage_keeps_its_offset(tmp_path):
    rng = np.random.default_rng(5)
    X = rng.standard_normal((40, 3))
    Y = np.sort(rng.random((40, 11)), axis=1)
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from skvprseq import SeqLengthRegressor

    model = make_pipeline(StandardScaler(), SeqLengthRegressor((4,), max_epochs=3, random_state=0))
    modulator = SeqLengthModulator(model, target_recall=0.5, coverage=0.7, cv=2, block_size=3)
    modulator.fit(X, Y)
    loaded = load_length_rule(save_length_rule(modulator, tmp_path / "covered"))
    assert loaded.offset_ == modulator.offset_
    assert_same_coverage(loaded.coverage_, modulator.coverage_)
    np.testing.assert_array_equal(loaded.predict(X), modulator.predict(X))


def test_an_ensemble_saves_each_network(fitted, tmp_path):
    _, windows, Y = fitted
    model = paper_pipeline(
        select__alpha=0.0,
        regress__hidden_layer_sizes=(8,),
        regress__max_epochs=3,
        regress__n_networks=3,
        regress__random_state=0,
    )
    modulator = SeqLengthModulator(model, target_recall=0.6).fit(windows, Y)
    directory = save_length_rule(modulator, tmp_path / "ensemble")
    weights = sorted(path.name for path in directory.glob("*.safetensors"))
    assert weights == [f"modulator.estimator_.regress.nets_.{i}.safetensors" for i in range(3)]
    loaded = load_length_rule(directory)
    regress = loaded.estimator_["regress"]
    assert len(regress.nets_) == 3 and regress.net_ is regress.nets_[0]
    _same_predictions(modulator, loaded, windows)
    # The mean of the three networks, each loaded on its own.
    X = modulator.estimator_[:-1].transform(windows).astype(np.float32)
    members = [net.predict(X).ravel() for net in regress.nets_]
    expected = regress.target_mean_ + regress.target_scale_ * np.mean(members, axis=0)
    np.testing.assert_allclose(regress.predict(X), expected, rtol=1e-6)


@pytest.mark.parametrize("name", ["paper_1_network", "paper_2_networks"])
def test_version_1_saves_still_load(name):
    # Written by the version before each class exported its own state; the raw predictions
    # beside them are those of the models that wrote them.
    loaded = load_length_rule(VERSION_1 / name)
    windows = np.load(VERSION_1 / "windows.npy")
    raw = np.load(VERSION_1 / f"paper_{name.split('_')[1]}_raw.npy")
    # Equal up to float32 rounding: the oldest torch and numpy allowed sum in another order.
    np.testing.assert_allclose(loaded.estimator_.predict(windows), raw, rtol=1e-6)
    lengths = np.arange(1, 22, 2)
    nearest = lengths[np.argmin(np.abs(raw[:, None] - lengths), axis=1)]
    assert np.all(np.abs(loaded.predict(windows) - nearest) <= 2)  # ties go to the longer


def test_a_version_1_localizer_still_loads():
    loaded = load_localizer(VERSION_1 / "adaptive_localizer", np.ones((30, 5)))
    assert isinstance(loaded.selector, QueryAdaptiveLength)
    assert loaded.selector.threshold_ == pytest.approx(0.7352376986892308)
    confidence = np.load(VERSION_1 / "confidence.npy")
    # The shortest length whose confidence reaches the threshold, else the longest.
    expected = [
        [next((L for L, c in zip(range(1, 22, 2), row) if c >= 0.7352376986892308), 21)]
        for chunk in confidence
        for row in chunk
    ]
    assert loaded.selector.predict(confidence).reshape(-1, 1).tolist() == expected


def test_each_rule_says_what_its_state_is():
    rule, _ = _rules()["fixed"]
    assert set(rule._save_state(storage=None)) == {"length_", "lengths_", "coverage_"}
    rule, _ = _rules()["adaptive"]
    state = rule._save_state(storage=None)
    assert set(state) == {"threshold_", "lengths_", "calibration_", "coverage_"}
    # Saves made before coverage_ have none; one that is not a mapping does not load.
    del state["coverage_"]
    rule._load_state(state, storage=None)
    assert rule.coverage_ is None
    with pytest.raises(ValueError, match="coverage_ must be a dict, got int"):
        rule._load_state({**state, "coverage_": 5}, storage=None)
    fixed, _ = _rules()["fixed, coverage"]
    with pytest.raises(ValueError, match="coverage_ must be a dict or None, got list"):
        fixed._load_state({**fixed._save_state(storage=None), "coverage_": []}, storage=None)


def test_a_loaded_manifest_must_hold_a_length_rule(tmp_path):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    manifest = _manifest(directory)
    manifest["estimator"] = {
        "class": "AppearanceVariation",
        **{section: {} for section in ("params", "children", "fitted", "arrays")},
    }
    _rewrite(directory, manifest)
    with pytest.raises(
        ValueError, match=r"holds a model of class AppearanceVariation, not a length rule"
    ):
        load_length_rule(directory)


# Hostile or foreign saves fail in one named line, and loads run on the CPU.


def _regressor_spec(manifest):
    """The SeqLengthRegressor's entry in the manifest of the ``fitted`` modulator."""
    return manifest["estimator"]["children"]["estimator_"]["steps"][3][1]


@pytest.mark.parametrize("device", ["cuda", "cuda:1", "meta"])
def test_cuda_model_loads_on_cpu(fitted, tmp_path, device):
    # A model fitted with device="cuda" is saved with that parameter; its weights are plain
    # safetensors (the tensors are moved to the CPU when written), as the CPU model's are.
    modulator, windows, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    manifest = _manifest(directory)
    _regressor_spec(manifest)["params"]["device"] = device
    _rewrite(directory, manifest)
    loaded = load_length_rule(directory)
    assert loaded.estimator_["regress"].device == "cpu"
    _same_predictions(modulator, loaded, windows)


def test_unusable_devices_are_named(fitted, tmp_path):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    with pytest.raises(ValueError, match=r"device='meta' holds no data"):
        load_length_rule(directory, device="meta")
    with pytest.raises(ValueError, match=r"device='warp-drive' is not a torch device"):
        load_length_rule(directory, device="warp-drive")
    import torch

    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match=r"device='cuda' cannot be used here"):
            load_length_rule(directory, device="cuda")


def _find_and_flip(path, needle):
    data = bytearray(path.read_bytes())
    offset = data.find(needle)
    assert offset > 0
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


def test_a_flipped_byte_in_state_npz_names_the_manifest(tmp_path):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    _find_and_flip(directory / "state.npz", np.arange(1, 22, 2).astype("<i8").tobytes())
    with pytest.raises(ValueError, match=r"modulator.json: .*state.npz.*(CRC|corrupt)"):
        load_length_rule(directory)


def _rewrite_npz(path, members):
    """Replace ``path`` by a zip of ``members`` (name -> bytes), stored uncompressed."""
    import zipfile

    path.unlink()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def _members(path):
    import zipfile

    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def test_a_non_array_member_in_state_npz_is_named(tmp_path):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    members = _members(directory / "state.npz")
    name = next(name for name in members if "lengths_" in name)
    members[name.removesuffix(".npy")] = members.pop(name)  # the same bytes, not an .npy member
    _rewrite_npz(directory / "state.npz", members)
    with pytest.raises(ValueError, match=r"modulator.json: .*state.npz.* not an array"):
        load_length_rule(directory)


def _set_compression_method(path, method):
    """Write ``method`` into every local and central header of the zip at ``path``."""
    data = bytearray(path.read_bytes())
    for signature, offset in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        start = data.find(signature)
        while start >= 0:
            data[start + offset : start + offset + 2] = method.to_bytes(2, "little")
            start = data.find(signature, start + 4)
    path.write_bytes(bytes(data))


def test_an_unknown_zip_method_names_the_manifest(tmp_path):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    _set_compression_method(directory / "state.npz", 99)
    with pytest.raises(ValueError, match=r"modulator.json: .*compression method"):
        load_length_rule(directory)


def test_a_manifest_without_a_model_is_refused(tmp_path):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    _rewrite(directory, {**_manifest(directory), "estimator": None})
    with pytest.raises(ValueError, match=r"modulator.json holds no model"):
        load_length_rule(directory)


@pytest.mark.parametrize("where", ["top", "estimator"])
def test_deeply_nested_json_is_refused(tmp_path, where):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    nested = "[" * 100_000 + "]" * 100_000
    if where == "top":
        text = json.dumps(_manifest(directory))[:-1] + f', "deep": {nested}}}'
    else:
        # Estimators nested inside estimators, each level valid on its own.
        inner = json.dumps(_manifest(directory)["estimator"])
        level = '{"class": "Pipeline", "params": {}, "fitted": {}, "children": {}, "arrays": {}, '
        level += '"steps": [["inner", '
        spec = level * 200 + inner + "]]}" * 200
        text = json.dumps({**_manifest(directory), "estimator": "@"}).replace('"@"', spec)
    (directory / "modulator.json").write_text(text)
    with pytest.raises(ValueError, match=r"modulator.json.* nested"):
        load_length_rule(directory)


@pytest.mark.parametrize("value", ["1e30", "1" + "0" * 30, "-5", "4", "3.7", "true"])
def test_fitted_lengths_off_the_grid_are_refused(tmp_path, value):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    text = (directory / "modulator.json").read_text().replace('"length_": 5', f'"length_": {value}')
    (directory / "modulator.json").write_text(text)
    with pytest.raises(ValueError, match=r"modulator.json: .*length_=.* is not one of lengths_"):
        load_length_rule(directory)


@pytest.mark.parametrize("value", ["NaN", "-1.0", '"high"'])
def test_a_tampered_threshold_is_refused(tmp_path, value):
    from skvprseq import OnlineLocalizer, QueryAdaptiveLength, load_localizer, save_localizer

    confidence = np.random.default_rng(3).random((4, 5, 11))
    adaptive = QueryAdaptiveLength(target_recall=0.5).fit(confidence, confidence > 0.5)
    reference = np.ones((30, 3))
    directory = save_localizer(OnlineLocalizer(reference, selector=adaptive), tmp_path / "qal")
    manifest = json.loads((directory / "localizer.json").read_text())
    manifest["estimator"]["fitted"]["threshold_"] = "@"
    text = json.dumps(manifest).replace('"@"', value)
    (directory / "localizer.json").write_text(text)
    with pytest.raises(ValueError, match=r"localizer.json: .*threshold_"):
        load_localizer(directory, reference)


def test_overwrite_keeps_files_the_save_did_not_write(tmp_path):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    for name in ("weights.safetensors", "run.history.json"):
        (directory / name).write_text("the user's")
        with pytest.raises(FileExistsError, match=f"holds {name}, which is not part of"):
            save_length_rule(fixed, directory, overwrite=True)
        assert (directory / name).read_text() == "the user's"
        (directory / name).unlink()
    assert load_length_rule(save_length_rule(fixed, directory, overwrite=True)).length_ == 5


def test_unreferenced_members_of_state_npz_are_never_read(tmp_path):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    members = _members(directory / "state.npz")
    # A member that cannot be read (its checksum fails), which the manifest never names.
    _rewrite_npz(directory / "state.npz", {**members, "junk.npy": b"JUNK" * 1000})
    _find_and_flip(directory / "state.npz", b"JUNK" * 1000)
    assert load_length_rule(directory).length_ == 5


def test_a_member_larger_than_a_model_is_refused_unread(tmp_path, monkeypatch):
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    directory = save_length_rule(fixed, tmp_path / "fixed")
    monkeypatch.setattr("skvprseq._store._MAX_ARRAY_BYTES", 64)
    with pytest.raises(ValueError, match=r"modulator.json: .*lengths_.* larger than"):
        load_length_rule(directory)


@pytest.mark.parametrize(("field", "value"), [("length", 10**12), ("lengths", [1, 3, 10**12])])
def test_a_saved_localizer_with_an_absurd_length_is_refused(tmp_path, field, value):
    from skvprseq import OnlineLocalizer, load_localizer, save_localizer

    reference = np.ones((30, 3))
    localizer = OnlineLocalizer(reference, length=3, lengths=[1, 3, 5])
    directory = save_localizer(localizer, tmp_path / "fixed")
    manifest = json.loads((directory / "localizer.json").read_text())
    manifest["localizer"][field] = value
    (directory / "localizer.json").write_text(json.dumps(manifest))
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"localizer.json: .*longer than"):
        load_localizer(directory, reference)
    assert time.perf_counter() - start < 5


def test_overwriting_a_version_1_save_keeps_the_users_files(tmp_path):
    import shutil

    directory = tmp_path / "old"
    shutil.copytree(VERSION_1 / "paper_1_network", directory)
    fixed = FixedSeqLength(5).fit([0, 0], np.full((2, 11), 0.6))
    (directory / "weights.safetensors").write_text("the user's")
    with pytest.raises(FileExistsError, match=r"holds weights\.safetensors, which is not part of"):
        save_length_rule(fixed, directory, overwrite=True)
    (directory / "weights.safetensors").unlink()
    assert load_length_rule(save_length_rule(fixed, directory, overwrite=True)).length_ == 5
    assert sorted(path.name for path in directory.iterdir()) == ["modulator.json", "state.npz"]


def test_a_file_the_manifest_does_not_list_is_not_read(fitted, tmp_path):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    manifest = _manifest(directory)
    manifest["files"] = [name for name in manifest["files"] if not name.endswith(".safetensors")]
    _rewrite(directory, manifest)
    with pytest.raises(ValueError, match=r"modulator.json: .*is not one of the files the manifest"):
        load_length_rule(directory)


@pytest.mark.parametrize("n_features", [10**9, 10**30])
def test_a_huge_feature_count_is_refused_before_allocation(fitted, tmp_path, n_features):
    modulator, _, _ = fitted
    directory = save_length_rule(modulator, tmp_path / "model")
    manifest = _manifest(directory)
    variation = manifest["estimator"]["children"]["estimator_"]["steps"][0][1]
    variation["fitted"]["n_features_in_"] = n_features
    _rewrite(directory, manifest)
    start = time.perf_counter()
    with pytest.raises(ValueError, match=rf"modulator.json: .*reads {n_features} features, more"):
        load_length_rule(directory)
    assert time.perf_counter() - start < 5
