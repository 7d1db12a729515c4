"""The localizer's own prior: a global search, or its own track (Definitions:
def-tracking-prior), against the plain-loop tracker; saving it; recovering from a kidnapped
start."""

import numpy as np
import pytest
from oracle import tracked_run, trailing_match
from routes import walk

from skvprseq import OnlineLocalizer, load_localizer, save_localizer


def driven(reference, places, seed=1, noise=0.5):
    """A second traverse at the (fractional) reference places ``places``, with noise."""
    rng = np.random.default_rng(seed)
    frames = np.clip(np.round(places).astype(np.int64), 0, len(reference) - 1)
    query = reference[frames] + noise * rng.standard_normal((len(frames), reference.shape[1]))
    return query.astype(np.float32), frames


def speeds(n_frames, start=0.0):
    """Places of a robot whose speed changes: 1, then 0.7, then 1.4 reference frames a frame."""
    speed = np.r_[np.full(n_frames // 3, 1.0), np.full(n_frames // 3, 0.7)]
    speed = np.r_[speed, np.full(n_frames - len(speed), 1.4)]
    return start + np.r_[0.0, np.cumsum(speed[:-1])]


@pytest.fixture(scope="module")
def route():
    _, reference = walk(500, 12, seed=3)
    query, frames = driven(reference, speeds(300, start=40.0))
    return query, reference, frames


def test_track_makes_the_plain_loop_trackers_decisions_frame_by_frame(route, oracle):
    query, reference, _ = route
    localizer = OnlineLocalizer(reference, length=5, prior="track", track_window=37)
    result = localizer.localize(query)
    expected = tracked_run(oracle.cosine(query, reference), 5, 37, 0.5, 2.0)
    np.testing.assert_array_equal(result.reference, [match for match, _, _ in expected])
    np.testing.assert_array_equal(result.tracked, [tracked for _, _, tracked in expected])
    # The route is easy: the localizer must lock on and stay locked through the changes of
    # speed (a tolerance of 3 frames), not search globally.
    assert result.tracked[20:].all() and not result.tracked[:10].any()
    # Step by step, the same decisions, and the windows the loop searched.
    localizer.reset()
    for t, (match, window, tracked) in enumerate(expected):
        # The window the next step will search (asking twice changes nothing).
        assert localizer._tracker.window() == (*window, tracked)
        found = localizer.step(query[t])
        assert (found.reference, found.tracked) == (match, tracked)
    assert localizer.n_seen == len(query)


def test_a_track_over_a_speed_range_follows_the_range_and_its_slopes(route, oracle):
    # The track's slopes come from the speed range (half its slowest, twice its fastest),
    # its matches from the speed range's sequences: the plain loop with the same bounds.
    query, reference, _ = route
    localizer = OnlineLocalizer(
        reference, length=1, lengths=[1], prior="track", track_window=37, speed_range=(0.6, 1.6)
    )
    assert (localizer._tracker.min_slope, localizer._tracker.max_slope) == (0.3, 3.2)
    result = localizer.localize(query)
    expected = tracked_run(oracle.cosine(query, reference), 1, 37, 0.3, 3.2)
    np.testing.assert_array_equal(result.reference, [match for match, _, _ in expected])
    np.testing.assert_array_equal(result.tracked, [tracked for _, _, tracked in expected])
    with pytest.raises(ValueError, match="speed_range does not combine with candidates"):
        OnlineLocalizer(reference, length=5, speed_range=(0.6, 1.6), candidates=10)


def test_global_searches_every_reference_frame(route, oracle):
    query, reference, _ = route
    result = OnlineLocalizer(reference, length=5, prior="global").localize(query[:60])
    similarity = oracle.cosine(query[:60], reference)
    expected = [trailing_match(similarity, t, (0, len(reference)), 5)[0] for t in range(60)]
    np.testing.assert_array_equal(result.reference, expected)
    assert not result.tracked.any()
    # The same as the whole reference given as the window.
    windowed = OnlineLocalizer(reference, length=5).localize(query[:60], [0, len(reference)])
    np.testing.assert_array_equal(windowed.reference, result.reference)


def test_a_kidnapped_robot_finds_itself_and_a_jump_is_recovered():
    _, reference = walk(600, 12, seed=5)
    # Switched on 350 frames into the route, then carried back to frame 60 after 150 frames.
    places = np.r_[350 + np.arange(150) * 1.2, 60 + np.arange(150) * 0.8]
    query, frames = driven(reference, places, seed=2)
    result = OnlineLocalizer(reference, length=5, prior="track", track_window=41).localize(query)
    correct = np.abs(result.reference - frames) <= 2
    assert not result.tracked[0]
    # Found within 30 frames of the start; after the jump, lost within the 20 off-track steps
    # it tolerates and found again 10 right global matches later; right from then on.
    for first, found in ((0, 30), (150, 45)):
        part = slice(first + found, first + 150)
        assert result.tracked[part].all()
        assert correct[part].mean() >= 0.95
    # After the jump the track is given up: global searches before it locks on again.
    assert not result.tracked[150 : 150 + 25].all()


def test_save_and_load_keep_the_prior(tmp_path, route):
    query, reference, _ = route
    localizer = OnlineLocalizer(reference, length=5, prior="track", track_window=31)
    save_localizer(localizer, tmp_path / "saved")
    loaded = load_localizer(tmp_path / "saved", reference)
    assert (loaded.prior, loaded.track_window) == ("track", 31)
    assert repr(loaded) == repr(localizer)
    first, again = localizer.localize(query), loaded.localize(query)
    np.testing.assert_array_equal(first.reference, again.reference)
    np.testing.assert_array_equal(first.tracked, again.tracked)


def test_a_save_without_a_prior_loads_without_one(tmp_path, small):
    import json

    save_localizer(OnlineLocalizer(small, length=3), tmp_path / "old")
    manifest = tmp_path / "old" / "localizer.json"
    contents = json.loads(manifest.read_text())
    # Saves made before the prior existed have neither key.
    for key in ("prior", "track_window"):
        contents["localizer"].pop(key, None)
    manifest.write_text(json.dumps(contents))
    loaded = load_localizer(tmp_path / "old", small)
    assert (loaded.prior, loaded.track_window) == (None, 75)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"prior": "gps"}, "'prior' parameter of OnlineLocalizer must be"),
        ({"prior": "track", "track_window": 0}, "'track_window' parameter of OnlineLocalizer"),
        ({"prior": "track", "track_window": 2.5}, "'track_window' parameter of OnlineLocalizer"),
        ({"prior": "track", "track_window": 41}, "track_window=41 is longer than the reference"),
    ],
)
def test_bad_prior_settings_are_refused(small, options, match):
    with pytest.raises(ValueError, match=match):
        OnlineLocalizer(small, length=3, **options)


def test_a_window_with_a_prior_and_none_without_are_refused(small):
    tracked = OnlineLocalizer(small, length=3, prior="track", track_window=10)
    with pytest.raises(ValueError, match="window must be None with prior='track'"):
        tracked.step(small[0], (0, 10))
    with pytest.raises(ValueError, match="windows must be None with prior='track'"):
        tracked.localize(small[:5], [0, 10])
    plain = OnlineLocalizer(small, length=3)
    with pytest.raises(ValueError, match="window is required without a prior"):
        plain.step(small[0])
    with pytest.raises(ValueError, match="windows is required without a prior"):
        plain.localize(small[:5])


def test_a_selector_searches_with_the_longest_length(route):
    from skvprseq import QueryAdaptiveLength

    query, reference, _ = route
    lengths = [1, 3, 5]
    # A threshold every match reaches: inside a window the adaptive length is the shortest.
    adaptive = QueryAdaptiveLength(0.0, lengths=lengths)
    adaptive.fit(np.zeros((1, 1, 3)), np.ones((1, 1, 3), bool))
    localizer = OnlineLocalizer(
        reference, selector=adaptive, lengths=lengths, prior="track", track_window=31
    )
    result = localizer.localize(query)
    assert result.tracked.any() and not result.tracked.all()
    np.testing.assert_array_equal(result.length, np.where(result.tracked, 1, 5))
    # A global search keeps the selector's lengths: the rule was calibrated for it.
    everywhere = OnlineLocalizer(reference, selector=adaptive, lengths=lengths, prior="global")
    assert (everywhere.localize(query[:30]).length == 1).all()
