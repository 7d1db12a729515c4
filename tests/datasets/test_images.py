"""Image folders: traverse order, every Pillow mode, refused files."""

import warnings

import numpy as np
import pytest
from PIL import Image

from skvprseq.datasets import load_image_folder


def _save(folder, name, array):
    Image.fromarray(array).save(folder / name)


def test_image_folder_natural_order_and_modes(tmp_path):
    gray = tmp_path / "gray"
    gray.mkdir()
    for index in (10, 2, 1, 33):
        _save(gray, f"frame{index}.png", np.full((4, 6), index, dtype=np.uint8))
    (gray / "notes.txt").write_text("not an image")
    (gray / "sub").mkdir()
    images = load_image_folder(gray)
    assert images.shape == (4, 4, 6) and images.dtype == np.uint8
    assert images[:, 0, 0].tolist() == [1, 2, 10, 33]

    mixed = tmp_path / "mixed"
    mixed.mkdir()
    _save(mixed, "0.png", np.full((4, 6), 7, dtype=np.uint8))
    _save(mixed, "1.PNG", np.full((4, 6, 3), (1, 2, 3), dtype=np.uint8))
    images = load_image_folder(mixed)
    assert images.shape == (2, 4, 6, 3)
    assert images[0, 0, 0].tolist() == [7, 7, 7] and images[1, 0, 0].tolist() == [1, 2, 3]
    assert load_image_folder(mixed, extensions=(".png",)).shape == (2, 4, 6, 3)


def test_image_folder_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such folder"):
        load_image_folder(tmp_path / "absent")
    (tmp_path / "file.png").write_bytes(b"x")
    with pytest.raises(NotADirectoryError, match="is not a folder"):
        load_image_folder(tmp_path / "file.png")
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "readme.md").write_text("no images here")
    with pytest.raises(ValueError, match="empty holds no images with extensions"):
        load_image_folder(empty)
    sizes = tmp_path / "sizes"
    sizes.mkdir()
    _save(sizes, "1.png", np.zeros((4, 6), dtype=np.uint8))
    _save(sizes, "2.png", np.zeros((4, 6), dtype=np.uint8))
    _save(sizes, "10.png", np.zeros((5, 6), dtype=np.uint8))
    with pytest.raises(ValueError, match=r"10.png is 6x5 but 1.png is 6x4: all images must have"):
        load_image_folder(sizes)
    broken = tmp_path / "broken"
    broken.mkdir()
    _save(broken, "1.png", np.zeros((4, 6), dtype=np.uint8))
    (broken / "2.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(ValueError, match=r"cannot read image .*2.jpg"):
        load_image_folder(broken)


def test_corridor_image_folders(corridor):
    query = load_image_folder(corridor / "query")
    reference = load_image_folder(corridor / "ref")
    assert query.shape == reference.shape == (111, 120, 160, 3)
    with Image.open(corridor / "query" / "0000010.jpg") as first:
        np.testing.assert_array_equal(query[10], np.asarray(first.convert("RGB")))


def test_nordland_image_folders_in_natural_order(nordland_folder):
    summer = load_image_folder(nordland_folder / "summer")
    winter = load_image_folder(nordland_folder / "winter")
    assert summer.shape == winter.shape == (1788, 32, 64, 3) and summer.dtype == np.uint8
    # images-00010.png ... images-17880.png, in the order of the numbers in the names.
    for index in (0, 9, 99, 1787):
        name = f"images-{10 * (index + 1):05d}.png"
        with Image.open(nordland_folder / "winter" / name) as frame:
            np.testing.assert_array_equal(winter[index], np.asarray(frame.convert("RGB")))
    # Grey values in RGB files; the train stands in a dark station for the first 17 summer frames.
    assert (summer[..., 0] == summer[..., 2]).all() and (winter[..., 1] == winter[..., 2]).all()
    brightness = summer.mean(axis=(1, 2, 3))
    assert brightness[:17].max() < 1 and brightness[17:].mean() > 20


# Every Pillow mode a camera writes, multi-page files, decompression bombs.

RAMP16 = (np.arange(24, dtype=np.uint32).reshape(4, 6) * 2849).astype(np.uint16)  # 0..65527


def _scaled16(values):
    """16-bit intensities on the 8-bit scale: round(v * 255 / 65535), one pixel at a time."""
    return np.array([[round(int(v) * 255 / 65535) for v in row] for row in values], dtype=np.uint8)


def _mode_image(mode):
    """An image of ``mode`` and the uint8 pixels the loader must return for it."""
    gray = np.arange(24, dtype=np.uint8).reshape(4, 6) * 10
    if mode == "1":
        bits = np.arange(24).reshape(4, 6) % 3 == 0
        return Image.fromarray(bits), np.where(bits, 255, 0).astype(np.uint8)
    if mode == "L":
        return Image.fromarray(gray), gray
    if mode == "I;16":
        return Image.fromarray(RAMP16), _scaled16(RAMP16)
    if mode == "I":
        return Image.fromarray(RAMP16.astype(np.int32)), _scaled16(RAMP16)
    if mode == "F":
        values = np.linspace(0, 1, 24, dtype=np.float32).reshape(4, 6)
        expected = np.array([[round(float(v) * 255) for v in row] for row in values])
        return Image.fromarray(values), expected.astype(np.uint8)
    colour = np.stack([gray, 255 - gray, np.full_like(gray, 7)], axis=-1)
    if mode == "RGB":
        return Image.fromarray(colour), colour
    if mode == "RGBA":
        alpha = np.full_like(gray, 100)[..., None]
        return Image.fromarray(np.concatenate([colour, alpha], axis=-1)), colour
    if mode == "P":
        image = Image.fromarray(gray // 10).convert("P")
        palette = [(i, 255 - i, i // 2) for i in range(256)]
        image.putpalette([channel for entry in palette for channel in entry])
        expected = np.array([[palette[v] for v in row] for row in gray // 10], dtype=np.uint8)
        return image, expected
    if mode == "CMYK":
        image = Image.new("CMYK", (6, 4), (10, 20, 30, 40))
        # Pillow's rule: R = (255 - C) (255 - K) / 255, rounded.
        pixel = [round((255 - value) * (255 - 40) / 255) for value in (10, 20, 30)]
        return image, np.broadcast_to(np.array(pixel, np.uint8), (4, 6, 3))
    raise AssertionError(mode)


@pytest.mark.parametrize(
    "mode, extension",
    [
        ("1", ".png"),
        ("L", ".png"),
        ("I;16", ".png"),
        ("I;16", ".tif"),
        ("I", ".tif"),
        ("F", ".tif"),
        ("RGB", ".png"),
        ("RGBA", ".png"),
        ("P", ".png"),
        ("CMYK", ".tif"),
        ("CMYK", ".jpg"),
    ],
)
def test_every_camera_mode_loads_at_full_range(tmp_path, mode, extension):
    image, expected = _mode_image(mode)
    image.save(tmp_path / f"0{extension}")
    with Image.open(tmp_path / f"0{extension}") as saved:
        # Pillow before 10 reads a 16-bit PNG back as mode "I", which loads the same.
        assert saved.mode == mode or (mode, extension, saved.mode) == ("I;16", ".png", "I")
    loaded = load_image_folder(tmp_path)
    assert loaded.dtype == np.uint8 and loaded.shape == (1, *expected.shape)
    if extension == ".jpg":  # lossy
        assert np.abs(loaded[0].astype(int) - expected).max() <= 3
    else:
        np.testing.assert_array_equal(loaded[0], expected)


def test_sixteen_bit_gray_is_scaled_not_clipped(tmp_path):
    Image.fromarray(RAMP16).save(tmp_path / "0.png")
    _save(tmp_path, "1.png", np.zeros((4, 6, 3), dtype=np.uint8))  # mixed: all RGB
    loaded = load_image_folder(tmp_path)
    assert loaded.shape == (2, 4, 6, 3)
    assert loaded[0].max() == 255 and len(np.unique(loaded[0])) == 24
    np.testing.assert_array_equal(loaded[0, ..., 1], _scaled16(RAMP16))


@pytest.mark.parametrize(
    "mode, values, message",
    [
        ("I", np.full((4, 6), 70000, dtype=np.int32), r"16-bit intensities in \[0, 65535\]"),
        ("I", np.full((4, 6), -1, dtype=np.int32), r"16-bit .*, got values from -1 to -1"),
        ("F", np.full((4, 6), 2.5, dtype=np.float32), r"floats in \[0, 1\], got values from"),
        ("F", np.full((4, 6), np.nan, dtype=np.float32), r"floats in \[0, 1\], got NaN or inf"),
    ],
)
def test_high_depth_values_outside_their_range_are_refused(tmp_path, mode, values, message):
    Image.fromarray(values).save(tmp_path / "0.tif")
    with pytest.raises(ValueError, match=f"0.tif of mode {mode} must hold {message}"):
        load_image_folder(tmp_path)


def test_multi_page_files_are_refused(tmp_path):
    pages = [Image.fromarray(np.full((4, 6), value, dtype=np.uint8)) for value in (1, 2, 3)]
    pages[0].save(tmp_path / "0.tif", save_all=True, append_images=pages[1:])
    with pytest.raises(ValueError, match=r"0.tif holds 3 pages or frames .* one image per file"):
        load_image_folder(tmp_path)


@pytest.mark.parametrize("limit", [20, 10])  # warns (25 > 20), errs (25 > 2 * 10) in Pillow
def test_decompression_bombs_are_refused(tmp_path, monkeypatch, limit):
    _save(tmp_path, "bomb.png", np.zeros((5, 5), dtype=np.uint8))
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", limit)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not only a warning: an error
        with pytest.raises(ValueError, match=r"refusing image .*bomb.png: .*decompression bomb"):
            load_image_folder(tmp_path)


def test_a_single_extension_string_is_one_extension(tmp_path):
    _save(tmp_path, "0.png", np.zeros((4, 6), dtype=np.uint8))
    _save(tmp_path, "1.bmp", np.zeros((4, 6), dtype=np.uint8))
    (tmp_path / "p").write_bytes(b"not an image")  # its suffix '' is no extension either
    assert load_image_folder(tmp_path, extensions=".png").shape == (1, 4, 6)
    assert load_image_folder(tmp_path, extensions="png").shape == (1, 4, 6)
    assert load_image_folder(tmp_path, extensions=["PNG", ".bmp"]).shape == (2, 4, 6)
    with pytest.raises(TypeError, match="extensions must be a string or"):
        load_image_folder(tmp_path, extensions=[1])


def test_equal_natural_keys_sort_by_name_whatever_the_listing(tmp_path, monkeypatch):
    names = ["1.png", "01.png", "a.png", "A.png", "001.png", "2.png"]
    for value, name in enumerate(names):
        _save(tmp_path, name, np.full((4, 6), value, dtype=np.uint8))
    expected = ["001.png", "01.png", "1.png", "2.png", "A.png", "a.png"]
    listing = sorted(tmp_path.iterdir())
    orders = []
    for order in (listing, listing[::-1]):
        monkeypatch.setattr(type(tmp_path), "iterdir", lambda self, order=order: iter(order))
        orders.append(load_image_folder(tmp_path)[:, 0, 0].tolist())
    assert orders[0] == orders[1] == [names.index(name) for name in expected]


# A dangling link is named, not skipped.


def test_a_dangling_image_link_is_refused(tmp_path):
    for index in (1, 3):
        _save(tmp_path, f"{index}.png", np.full((4, 6), index, dtype=np.uint8))
    (tmp_path / "2.png").symlink_to(tmp_path / "missing.png")
    with pytest.raises(ValueError, match=r"2.png is a link to .*missing.png, which does not"):
        load_image_folder(tmp_path)


def test_a_fifo_named_like_an_image_is_refused_not_read(tmp_path):
    import os

    _save(tmp_path, "1.png", np.zeros((4, 6), dtype=np.uint8))
    os.mkfifo(tmp_path / "2.png")  # reading it would block forever
    with pytest.raises(ValueError, match=r"2.png is not a regular file \(a FIFO"):
        load_image_folder(tmp_path)
