"""The descriptor cache: whole entries or none, an unwritable cache warned about and passed by,
descriptors equal to describing the folder directly."""

import numpy as np
import pytest

from skvprseq.datasets import load_image_folder
from skvprseq.datasets._descriptor_cache import describe_folder
from skvprseq.datasets._descriptor_spec import parse_descriptor

Image = pytest.importorskip("PIL.Image")


@pytest.fixture
def folder(tmp_path):
    images = tmp_path / "images"
    images.mkdir()
    rng = np.random.default_rng(0)
    for index in range(12):
        Image.fromarray(rng.integers(0, 256, (4, 6, 3), dtype=np.uint8)).save(
            images / f"{index}.png"
        )
    return images


def test_an_entry_is_stored_whole_and_read_back_exactly(folder, tmp_path):
    spec = parse_descriptor("raw")
    cache = tmp_path / "cache"
    stored = describe_folder(folder, spec, cache=cache)
    plain = load_image_folder(folder).reshape(12, -1).astype(np.float32)
    np.testing.assert_array_equal(stored.descriptors, plain)
    assert stored.source == "stored" and stored.image_shape == (4, 6, 3)
    # Written under a temporary name and renamed: nothing else is left in the folder.
    assert [path.name for path in cache.iterdir()] == [stored.entry.name]
    again = describe_folder(folder, spec, cache=cache)
    assert again.source == "cached" and again.entry == stored.entry
    np.testing.assert_array_equal(again.descriptors, plain)
    assert describe_folder(folder, spec).source == "described"


def test_an_unwritable_cache_is_warned_about_and_the_descriptors_still_given(folder, tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    with pytest.warns(UserWarning, match="cannot write the descriptor cache .*not kept"):
        described = describe_folder(folder, parse_descriptor("thumbnail"), cache=blocked)
    assert described.source == "described" and described.descriptors.shape == (12, 2048)


def test_the_spec_is_a_string():
    with pytest.raises(TypeError, match="descriptor must be a string"):
        parse_descriptor(3)
    assert parse_descriptor(" thumbnail : patch=8 ").label == "thumbnail:size=32x64,patch=8"
    assert parse_descriptor("hog").label == "hog:size=64x128,cell=16,block=2,orientations=9"
