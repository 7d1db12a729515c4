"""save_localizer and load_localizer: round trips of every length rule, without pickle."""

import json

import numpy as np
import pytest
from routes import chunk_windows, trailing_sweep_outcomes, walk

from skvprseq import (
    FixedSeqLength,
    OnlineLocalizer,
    QueryAdaptiveLength,
    SeqLengthModulator,
    aligned_windows,
    load_length_rule,
    load_localizer,
    make_chunks,
    save_length_rule,
    save_localizer,
    sequence_sweep,
)
from skvprseq.online._persistence import saved_alignment

# Persistence.


def test_save_and_load_a_fixed_length_localizer(tmp_path, small):
    localizer = OnlineLocalizer(small, length=5, lengths=[1, 5, 9], metric="euclidean", exclusion=3)
    directory = save_localizer(localizer, tmp_path / "fixed")
    loaded = load_localizer(directory, small)
    assert (loaded.length, loaded.lengths.tolist(), loaded.metric, loaded.exclusion) == (
        5,
        [1, 5, 9],
        "euclidean",
        3,
    )
    assert loaded.selector is None
    # The real-routes settings are kept.
    routes = OnlineLocalizer(small, length=5, velocities=(0.8, 1.25), ref_scale=2.0, enhance=3)
    routes = load_localizer(save_localizer(routes, tmp_path / "routes"), small)
    assert (routes.velocities.tolist(), routes.ref_scale, routes.enhance) == ([0.8, 1.25], 2.0, 3)
    with pytest.raises(
        ValueError, match="reference has 4 features but the localizer was saved for 6"
    ):
        load_localizer(directory, small[:, :4])
    with pytest.raises(FileExistsError, match="not an empty directory"):
        save_localizer(localizer, directory)
    with pytest.raises(FileNotFoundError, match="not a directory from save_localizer"):
        load_localizer(
            save_length_rule(FixedSeqLength(3).fit([0], np.ones((1, 11))), tmp_path / "m"), small
        )
    with pytest.raises(FileNotFoundError, match="not a directory from save_length_rule"):
        load_length_rule(directory)
    with pytest.raises(
        TypeError,
        match=r"The 'localizer' parameter of save_localizer must be an instance of "
        r"'skvprseq\.online\._localizer\.OnlineLocalizer'\. Got FixedSeqLength\(\) instead\.",
    ):
        save_localizer(FixedSeqLength(), tmp_path / "x")


def test_a_save_records_the_alignment_its_rule_was_calibrated_with(tmp_path, small):
    localizer = OnlineLocalizer(small, length=5)
    for alignment in ("centered", "trailing"):
        directory = save_localizer(localizer, tmp_path / alignment, alignment=alignment)
        manifest = json.loads((directory / "localizer.json").read_text())
        assert manifest["calibration"] == {"alignment": alignment}
        assert load_localizer(directory, small).length == 5
        assert saved_alignment(directory) == alignment
    # Saves without it (all of them before the key existed) load, and say nothing.
    plain = save_localizer(localizer, tmp_path / "plain")
    assert "calibration" not in json.loads((plain / "localizer.json").read_text())
    assert load_localizer(plain, small).length == 5 and saved_alignment(plain) is None
    with pytest.raises(
        ValueError,
        match=r"The 'alignment' parameter of save_localizer must be a str among .* Got 'causal'",
    ):
        save_localizer(localizer, tmp_path / "bad", alignment="causal")
    manifest_path = tmp_path / "trailing" / "localizer.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["calibration"] = {"alignment": "sideways"}
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"localizer\.json: the calibration must be"):
        load_localizer(tmp_path / "trailing", small)


def test_save_and_load_a_query_adaptive_localizer(tmp_path, paper_lengths):
    query, reference = walk(300, 12, seed=19, noise=1.5)
    chunks = make_chunks(300, size=30, step=30)
    sweep, _ = trailing_sweep_outcomes(query, reference, chunks, paper_lengths)
    adaptive = QueryAdaptiveLength(target_recall=0.7, evidence="sum")
    adaptive.fit(sweep.confidence, sweep.correct)
    localizer = OnlineLocalizer(reference, selector=adaptive, exclusion=2)
    windows = chunk_windows(chunks)
    loaded = load_localizer(save_localizer(localizer, tmp_path / "adaptive"), reference)
    assert isinstance(loaded.selector, QueryAdaptiveLength)
    assert loaded.selector.evidence == "sum"
    assert loaded.selector.threshold_ == adaptive.threshold_
    for key, value in adaptive.calibration_.items():
        np.testing.assert_array_equal(loaded.selector.calibration_[key], value)
    first, second = localizer.localize(query, windows), loaded.localize(query, windows)
    np.testing.assert_array_equal(first.length, second.length)
    np.testing.assert_array_equal(first.reference, second.reference)


def test_save_and_load_a_paper_modulator_localizer(tmp_path):
    pytest.importorskip("safetensors")
    from skvprseq import paper_pipeline

    query, reference = walk(400, 16, seed=20, noise=1.5)
    chunks = make_chunks(400, size=30, step=10)
    sweep, _ = trailing_sweep_outcomes(query, reference, chunks, list(range(1, 22, 2)))
    model = paper_pipeline(
        select__alpha=0.0,
        regress__hidden_layer_sizes=(8,),
        regress__max_epochs=5,
        regress__random_state=0,
    )
    modulator = SeqLengthModulator(model, target_recall=0.8).fit(
        chunks.reference_windows(reference), sweep.recall
    )
    localizer = OnlineLocalizer(reference, selector=modulator)
    loaded = load_localizer(save_localizer(localizer, tmp_path / "paper"), reference)
    windows = aligned_windows(400, size=30)
    np.testing.assert_array_equal(
        loaded.localize(query, windows).length, localizer.localize(query, windows).length
    )


@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
def test_duplicate_reference_frames_tie_to_the_first_copy_offline_and_online(metric):
    # Real-valued descriptors (whose products BLAS rounds by position) with a stretch of the
    # reference recorded twice; the query drives the second copy. Both copies tie exactly at
    # every length, and the match goes to the first, in the sweep as in the localizer.
    rng = np.random.default_rng(21)
    reference = rng.random((160, 200)).astype(np.float32)
    reference[100:140] = reference[20:60]
    query = reference[100:140] + 0.05 * rng.random((40, 200)).astype(np.float32)
    chunks = make_chunks(40, size=40, step=40, n_reference=160)
    chunks = type(chunks)(
        chunks.query_start, np.array([0]), 40, 160, 40, 160
    )  # one window: the whole reference
    first_copy = np.zeros((40, 160), dtype=bool)
    first_copy[np.arange(40), np.arange(20, 60)] = True
    sweep = sequence_sweep(
        query,
        reference,
        first_copy,
        chunks,
        lengths=[1, 3, 7],
        metric=metric,
        alignment="trailing",
        per_query=True,
        progress=False,
    )
    assert sweep.correct.all()
    for length in (1, 3, 7):
        result = OnlineLocalizer(reference, length=length, lengths=[1, 3, 7], metric=metric)
        matched = result.localize(query, np.array([0, 160])).reference
        np.testing.assert_array_equal(matched, np.arange(20, 60))


@pytest.mark.parametrize("n_features", ["6", 6.0, True, None])
def test_a_feature_count_of_the_wrong_type_is_refused_as_such(tmp_path, small, n_features):
    directory = save_localizer(OnlineLocalizer(small, length=5), tmp_path / "fixed")
    manifest = json.loads((directory / "localizer.json").read_text())
    manifest["localizer"]["n_features"] = n_features
    (directory / "localizer.json").write_text(json.dumps(manifest))
    shown = type(n_features).__name__
    with pytest.raises(
        ValueError,
        match=rf"localizer.json: the localizer setting n_features must be an integer, "
        rf"got .*\({shown}\)",
    ):
        load_localizer(directory, small)


def test_a_speed_range_is_saved_and_loaded(small, tmp_path):
    localizer = OnlineLocalizer(small, length=5, speed_range=(0.6, 1.6), ref_scale=1.5)
    save_localizer(localizer, tmp_path / "ranged")
    loaded = load_localizer(tmp_path / "ranged", small)
    assert loaded.speed_range == (0.6, 1.6) and loaded.ref_scale == 1.5
    np.testing.assert_array_equal(loaded.velocities, localizer.velocities)
    query = small[::-1] + 0.01
    windows = np.c_[np.zeros(40, dtype=int), np.full(40, 40)]
    np.testing.assert_array_equal(
        loaded.localize(query, windows).reference, localizer.localize(query, windows).reference
    )
