import math
import pickle
import sys
import warnings

import h5py
import numpy as np
import pytest
import scipy.io
from PIL import Image

from skvprseq.datasets import (
    ground_truth_from_position_files,
    load_descriptors,
    load_ground_truth,
    load_image_folder,
    load_positions,
)


@pytest.fixture
def matrix():
    return np.arange(24, dtype=np.float32).reshape(6, 4)


def test_npy_is_memory_mapped_by_default(tmp_path, matrix):
    path = tmp_path / "query.npy"
    np.save(path, matrix)
    mapped = load_descriptors(path)
    assert isinstance(mapped, np.memmap)
    assert not mapped.flags.writeable
    np.testing.assert_array_equal(mapped, matrix)
    read = load_descriptors(str(path), mmap=False)
    assert not isinstance(read, np.memmap)
    np.testing.assert_array_equal(read, matrix)


def test_npz_key_selection(tmp_path, matrix):
    single = tmp_path / "single.npz"
    np.savez(single, descriptors=matrix)
    np.testing.assert_array_equal(load_descriptors(single), matrix)
    several = tmp_path / "several.npz"
    np.savez_compressed(several, query=matrix, reference=2 * matrix)
    np.testing.assert_array_equal(load_descriptors(several, key="reference"), 2 * matrix)
    with pytest.raises(ValueError, match=r"several arrays \(query, reference\); pass key="):
        load_descriptors(several)
    with pytest.raises(ValueError, match=r"no array named 'ref'; the file holds: query, reference"):
        load_descriptors(several, key="ref")


def test_mat_v5(tmp_path, matrix):
    path = tmp_path / "features.mat"
    scipy.io.savemat(path, {"Q": matrix, "R": matrix + 1})
    np.testing.assert_array_equal(load_descriptors(path, key="Q"), matrix)
    with pytest.raises(ValueError, match=r"several arrays \(Q, R\)"):
        load_descriptors(path)


def _write_matlab_v73(path, variables):
    """An HDF5 file laid out as MATLAB writes v7.3 MAT-files (512-byte header, column-major)."""
    with h5py.File(path, "w", userblock_size=512) as handle:
        for name, value in variables.items():
            # MATLAB writes its column-major memory as is: h5py reads the transpose.
            handle.create_dataset(name, data=np.asarray(value).T)
        handle.create_group("#refs#").create_dataset("a", data=np.zeros(3))
    with open(path, "r+b") as handle:
        handle.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(116))


def test_mat_v73_is_read_with_h5py_and_transposed_back(tmp_path, matrix):
    path = tmp_path / "features_v73.mat"
    _write_matlab_v73(path, {"descriptors": matrix})
    loaded = load_descriptors(path)
    assert loaded.shape == (6, 4)
    np.testing.assert_array_equal(loaded, matrix)
    assert loaded.flags.c_contiguous


def test_hdf5_contiguous_is_memory_mapped_and_chunked_is_read(tmp_path, matrix):
    path = tmp_path / "features.h5"
    with h5py.File(path, "w") as handle:
        handle["traverse/query"] = matrix
        handle.create_dataset("packed", data=3 * matrix, chunks=(2, 4), compression="gzip")
    mapped = load_descriptors(path, key="traverse/query")
    assert isinstance(mapped, np.memmap)
    np.testing.assert_array_equal(mapped, matrix)
    packed = load_descriptors(path, key="packed")
    assert not isinstance(packed, np.memmap)
    np.testing.assert_array_equal(packed, 3 * matrix)
    np.testing.assert_array_equal(load_descriptors(path, key="packed", mmap=False), 3 * matrix)
    with pytest.raises(ValueError, match=r"several arrays \(packed, traverse/query\)"):
        load_descriptors(path)
    with pytest.raises(ValueError, match=r"no array named 'query'; the file holds: packed"):
        load_descriptors(path, key="query")


def test_missing_h5py_says_how_to_install(tmp_path, matrix, monkeypatch):
    path = tmp_path / "features.hdf5"
    with h5py.File(path, "w") as handle:
        handle["x"] = matrix
    monkeypatch.setitem(sys.modules, "h5py", None)
    with pytest.raises(ImportError, match=r'needs h5py: pip install "skvprseq\[io\]"'):
        load_descriptors(path)


def test_pickled_descriptors_need_the_opt_in(tmp_path):
    rows = np.empty(3, dtype=object)
    for i in range(3):
        rows[i] = np.full(4, float(i))
    path = tmp_path / "pickled.npy"
    np.save(path, rows, allow_pickle=True)
    with pytest.raises(ValueError, match="pickled object array; loading a pickle can execute"):
        load_descriptors(path)
    loaded = load_descriptors(path, allow_pickle=True)
    np.testing.assert_array_equal(loaded, np.repeat(np.arange(3.0), 4).reshape(3, 4))


@pytest.mark.parametrize(
    ("name", "content", "error", "match"),
    [
        ("cube.npy", np.zeros((2, 3, 4)), ValueError, r"must be a 2-D .* got shape \(2, 3, 4\)"),
        ("vector.npy", np.zeros(5), ValueError, r"must be a 2-D .* got shape \(5,\)"),
        ("words.npy", np.array([["a", "b"]]), TypeError, "descriptors must be numbers"),
        ("flags.npy", np.ones((3, 3), dtype=bool), TypeError, "descriptors must be numbers"),
    ],
)
def test_descriptor_content_errors_name_the_file(tmp_path, name, content, error, match):
    path = tmp_path / name
    np.save(path, content)
    with pytest.raises(error, match=match) as info:
        load_descriptors(path)
    assert name in str(info.value)


def test_descriptor_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no such file: .*absent\.npy"):
        load_descriptors(tmp_path / "absent.npy")
    with pytest.raises(ValueError, match="is not a file"):
        load_descriptors(tmp_path)
    (tmp_path / "descriptors.pt").write_bytes(b"x")
    with pytest.raises(ValueError, match=r"unknown extension '\.pt' for descriptors"):
        load_descriptors(tmp_path / "descriptors.pt")
    for name in ("broken.npy", "broken.npz", "broken.mat", "broken.h5"):
        (tmp_path / name).write_bytes(b"not what it claims to be")
        with pytest.raises(ValueError, match=f"cannot read .*{name}"):
            load_descriptors(tmp_path / name)
    np.save(tmp_path / "ok.npy", np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"key= selects an array in \.npz"):
        load_descriptors(tmp_path / "ok.npy", key="x")


PAIRS = [(0, 0), (0, 1), (1, 1), (2, 1), (2, 3), (3, 3)]


def test_ground_truth_pairs_from_every_format(oracle, tmp_path):
    expected = oracle.dense_ground_truth(PAIRS, 4, 5)
    pairs = np.array(PAIRS)
    np.save(tmp_path / "pairs.npy", pairs)
    np.savez(tmp_path / "pairs.npz", gt=pairs)
    scipy.io.savemat(tmp_path / "pairs.mat", {"gt": pairs})
    (tmp_path / "pairs.csv").write_text(
        "query,reference\n" + "\n".join(f"{q},{r}" for q, r in PAIRS) + "\n"
    )
    (tmp_path / "pairs.txt").write_text(
        "# query reference\n" + "\n".join(f"{q}  {r}" for q, r in PAIRS) + "\n"
    )
    for name in ("pairs.npy", "pairs.npz", "pairs.mat", "pairs.csv", "pairs.txt"):
        gt = load_ground_truth(tmp_path / name, 4, 5)
        assert gt.shape == (4, 5) and gt.dtype == bool
        np.testing.assert_array_equal(gt.toarray(), expected, err_msg=name)


def test_ground_truth_dense_matrices(oracle, tmp_path):
    expected = oracle.dense_ground_truth(PAIRS, 4, 5)
    np.save(tmp_path / "dense.npy", expected)
    scipy.io.savemat(tmp_path / "logical.mat", {"gt": expected})  # loads as uint8 0/1
    np.savetxt(tmp_path / "dense.csv", expected.astype(int), fmt="%d", delimiter=",")
    for name in ("dense.npy", "logical.mat", "dense.csv"):
        np.testing.assert_array_equal(
            load_ground_truth(tmp_path / name, 4, 5).toarray(), expected, err_msg=name
        )


def test_ground_truth_vpr_bench_pickle_needs_the_opt_in(oracle, tmp_path):
    rows = np.empty((4, 2), dtype=object)
    for query in range(4):
        rows[query, 0] = query
        rows[query, 1] = [r for q, r in PAIRS if q == query]
    path = tmp_path / "ground_truth_new.npy"
    np.save(path, rows, allow_pickle=True)
    with pytest.raises(ValueError, match="pass allow_pickle=True only for a file you trust"):
        load_ground_truth(path, 4, 5)
    gt = load_ground_truth(path, 4, 5, allow_pickle=True)
    np.testing.assert_array_equal(gt.toarray(), oracle.dense_ground_truth(PAIRS, 4, 5))


def test_ground_truth_frame_count_mismatch_names_the_file(tmp_path):
    np.save(tmp_path / "pairs.npy", np.array(PAIRS))
    with pytest.raises(ValueError, match=r"pairs.npy: ground_truth reference indices must lie"):
        load_ground_truth(tmp_path / "pairs.npy", 4, 3)
    np.save(tmp_path / "dense.npy", np.ones((4, 5), dtype=bool))
    with pytest.raises(ValueError, match=r"dense.npy: ground_truth must have shape .* \(4, 6\)"):
        load_ground_truth(tmp_path / "dense.npy", 4, 6)


def test_ground_truth_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_ground_truth(tmp_path / "gt.npy", 2, 2)
    (tmp_path / "gt.json").write_text("{}")
    with pytest.raises(ValueError, match=r"unknown extension '\.json' for ground truth"):
        load_ground_truth(tmp_path / "gt.json", 2, 2)
    (tmp_path / "words.csv").write_text("a,b\nc,d\n")
    with pytest.raises(TypeError, match=r"words\.csv must hold numbers"):
        load_ground_truth(tmp_path / "words.csv", 2, 2)
    (tmp_path / "ragged.csv").write_text("0,1\n1\n")
    with pytest.raises(ValueError, match="different numbers of columns"):
        load_ground_truth(tmp_path / "ragged.csv", 2, 2)
    (tmp_path / "empty.txt").write_text("# nothing\n")
    with pytest.raises(ValueError, match=r"empty\.txt holds no data"):
        load_ground_truth(tmp_path / "empty.txt", 2, 2)


def test_corridor_ground_truth_files_agree(corridor):
    pairs, pickled = corridor / "ground_truth_pairs.npy", corridor / "ground_truth_new.npy"
    from_pairs = load_ground_truth(pairs, 111, 111)
    from_pickle = load_ground_truth(pickled, 111, 111, allow_pickle=True)
    assert from_pairs.nnz == 549
    assert (from_pairs != from_pickle).nnz == 0


def test_positions_by_header(tmp_path):
    (tmp_path / "xy.csv").write_text("x,y\n1.5,2\n3,4\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "xy.csv"), [[1.5, 2], [3, 4]])
    (tmp_path / "ins.csv").write_text("timestamp,northing,easting,altitude\n0,10,20,1\n1,11,21,1\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "ins.csv"), [[20, 10], [21, 11]])
    (tmp_path / "bare.txt").write_text("5 6\n7 8\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "bare.txt"), [[5, 6], [7, 8]])
    (tmp_path / "named.csv").write_text("t,px,py\n0,1,2\n")
    np.testing.assert_array_equal(
        load_positions(tmp_path / "named.csv", columns=("px", "py")), [[1, 2]]
    )
    np.testing.assert_array_equal(load_positions(tmp_path / "named.csv", columns=(2, 1)), [[2, 1]])
    with pytest.raises(ValueError, match="found no position columns"):
        load_positions(tmp_path / "named.csv")
    with pytest.raises(ValueError, match="no column named 'pz'"):
        load_positions(tmp_path / "named.csv", columns=("px", "pz"))


def test_lat_lon_positions_give_metric_distances(tmp_path):
    (tmp_path / "gps.csv").write_text("latitude,longitude\n59.0,10.0\n59.001,10.0\n59.0,10.002\n")
    ecef = load_positions(tmp_path / "gps.csv")
    assert ecef.shape == (3, 3)

    def haversine(lat1, lon1, lat2, lon2, radius=6371008.8):
        p1, p2 = math.radians(lat1), math.radians(lat2)
        dp, dl = p2 - p1, math.radians(lon2 - lon1)
        a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
        return 2 * radius * math.asin(math.sqrt(a))

    north = np.linalg.norm(ecef[1] - ecef[0])
    east = np.linalg.norm(ecef[2] - ecef[0])
    # The ellipsoid and the sphere agree to within half a percent at these distances.
    assert north == pytest.approx(haversine(59.0, 10.0, 59.001, 10.0), rel=5e-3)
    assert east == pytest.approx(haversine(59.0, 10.0, 59.0, 10.002), rel=5e-3)


def test_ground_truth_from_position_files(oracle, tmp_path):
    rng = np.random.default_rng(0)
    query, reference = rng.uniform(0, 20, (15, 2)), rng.uniform(0, 20, (25, 2))
    np.savetxt(tmp_path / "q.csv", query, delimiter=",", header="easting,northing", comments="")
    np.savetxt(tmp_path / "r.csv", reference, delimiter=",", header="x,y", comments="")
    gt = ground_truth_from_position_files(tmp_path / "q.csv", tmp_path / "r.csv", radius=4.0)
    np.testing.assert_array_equal(gt.toarray(), oracle.within_radius(query, reference, 4.0))
    (tmp_path / "gps.csv").write_text("lat,lon\n" + "59,10\n" * 25)
    with pytest.raises(ValueError, match="different kinds of positions"):
        ground_truth_from_position_files(tmp_path / "q.csv", tmp_path / "gps.csv", radius=4.0)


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


# Issue 11, item 2: a pickle renamed .npz must not run, even with allow_pickle=True.


class _Payload:
    """Unpickling it creates a file: proof that the pickle's code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_issue11_a_pickle_renamed_npz_is_refused_unread(tmp_path):
    marker = tmp_path / "payload_ran"
    path = tmp_path / "descriptors.npz"
    path.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ValueError, match=r"descriptors\.npz as a \.npz file: it does not start"):
        load_descriptors(path, allow_pickle=True)
    with pytest.raises(ValueError, match="does not start with the zip magic"):
        load_ground_truth(path, 4, 5, allow_pickle=True)
    assert not marker.exists()
    # A real archive of object arrays still loads with the opt-in.
    rows = np.empty(2, dtype=object)
    rows[:] = [np.zeros(3), np.ones(3)]
    np.savez(tmp_path / "rows.npz", rows=rows)
    np.testing.assert_array_equal(
        load_descriptors(tmp_path / "rows.npz", allow_pickle=True), [[0, 0, 0], [1, 1, 1]]
    )


# Issue 11, item 4: every Pillow mode a camera writes, multi-page files, decompression bombs.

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
def test_issue11_every_camera_mode_loads_at_full_range(tmp_path, mode, extension):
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


def test_issue11_sixteen_bit_gray_is_scaled_not_clipped(tmp_path):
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
def test_issue11_high_depth_values_outside_their_range_are_refused(tmp_path, mode, values, message):
    Image.fromarray(values).save(tmp_path / "0.tif")
    with pytest.raises(ValueError, match=f"0.tif of mode {mode} must hold {message}"):
        load_image_folder(tmp_path)


def test_issue11_multi_page_files_are_refused(tmp_path):
    pages = [Image.fromarray(np.full((4, 6), value, dtype=np.uint8)) for value in (1, 2, 3)]
    pages[0].save(tmp_path / "0.tif", save_all=True, append_images=pages[1:])
    with pytest.raises(ValueError, match=r"0.tif holds 3 pages or frames .* one image per file"):
        load_image_folder(tmp_path)


@pytest.mark.parametrize("limit", [20, 10])  # warns (25 > 20), errs (25 > 2 * 10) in Pillow
def test_issue11_decompression_bombs_are_refused(tmp_path, monkeypatch, limit):
    _save(tmp_path, "bomb.png", np.zeros((5, 5), dtype=np.uint8))
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", limit)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not only a warning: an error
        with pytest.raises(ValueError, match=r"refusing image .*bomb.png: .*decompression bomb"):
            load_image_folder(tmp_path)


# Issue 11, item 10: tables, GPS values, MATLAB vectors, extensions, order, HDF5 links.


def test_issue11_tab_separated_tables_load(oracle, tmp_path):
    (tmp_path / "pairs.txt").write_text(
        "query\treference\n" + "".join(f"{q}\t{r}\n" for q, r in PAIRS)
    )
    np.testing.assert_array_equal(
        load_ground_truth(tmp_path / "pairs.txt", 4, 5).toarray(),
        oracle.dense_ground_truth(PAIRS, 4, 5),
    )
    (tmp_path / "xy.txt").write_text("x\ty\n1.5\t2\n3 \t 4\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "xy.txt"), [[1.5, 2], [3, 4]])


@pytest.mark.parametrize(
    "rows, message",
    [
        ("95,10\n", r"latitude must be in degrees in \[-90, 90\], got 95 in data row 1"),
        ("59,400\n", r"longitude must be in degrees in \[-180, 360\], got 400 in data row 1"),
        ("nan,10\n", "latitude must be finite: row 1 holds NaN or inf"),
        ("59,inf\n", "longitude must be finite: row 1 holds NaN or inf"),
    ],
)
def test_issue11_impossible_gps_values_name_the_file(tmp_path, rows, message):
    (tmp_path / "gps.csv").write_text("lat,lon\n59,10\n" + rows)
    with pytest.raises(ValueError, match=f"gps.csv: {message}"):
        load_positions(tmp_path / "gps.csv")


def test_issue11_nan_positions_name_the_file(tmp_path):
    (tmp_path / "xy.csv").write_text("x,y\n1,2\n3,nan\n")
    with pytest.raises(ValueError, match=r"xy\.csv: positions must be finite: row 1 holds NaN"):
        load_positions(tmp_path / "xy.csv")
    with pytest.raises(ValueError, match=r"xy\.csv: positions must be finite"):
        ground_truth_from_position_files(tmp_path / "xy.csv", tmp_path / "xy.csv", radius=1.0)


@pytest.mark.parametrize(
    "columns, error, message",
    [
        ((1.7, 0), TypeError, "columns must be an integer, got 1.7"),
        ((True, 0), TypeError, "columns must be an integer, got True"),
        ((-1, 0), ValueError, "columns must be >= 0"),
        ("xy", ValueError, r"columns must be a pair \(x column, y column\)"),
        ((0,), ValueError, "columns must be a pair"),
    ],
)
def test_issue11_position_columns_are_checked(tmp_path, columns, error, message):
    (tmp_path / "named.csv").write_text("t,px,py\n0,1,2\n")
    with pytest.raises(error, match=message):
        load_positions(tmp_path / "named.csv", columns=columns)


@pytest.mark.parametrize("vector", [np.arange(5.0), np.arange(5.0)[:, None]])
def test_issue11_a_matlab_vector_is_not_one_frame(tmp_path, vector):
    scipy.io.savemat(tmp_path / "v5.mat", {"d": vector})
    _write_matlab_v73(tmp_path / "v73.mat", {"d": np.atleast_2d(vector)})
    for name in ("v5.mat", "v73.mat"):
        with pytest.raises(ValueError, match=f"{name}: .* got a MATLAB vector of shape"):
            load_descriptors(tmp_path / name)


def test_issue11_a_single_extension_string_is_one_extension(tmp_path):
    _save(tmp_path, "0.png", np.zeros((4, 6), dtype=np.uint8))
    _save(tmp_path, "1.bmp", np.zeros((4, 6), dtype=np.uint8))
    (tmp_path / "p").write_bytes(b"not an image")  # its suffix '' is no extension either
    assert load_image_folder(tmp_path, extensions=".png").shape == (1, 4, 6)
    assert load_image_folder(tmp_path, extensions="png").shape == (1, 4, 6)
    assert load_image_folder(tmp_path, extensions=["PNG", ".bmp"]).shape == (2, 4, 6)
    with pytest.raises(TypeError, match="extensions must be a string or"):
        load_image_folder(tmp_path, extensions=[1])


def test_issue11_equal_natural_keys_sort_by_name_whatever_the_listing(tmp_path, monkeypatch):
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


def test_issue11_hdf5_external_links_are_followed(tmp_path, matrix):
    with h5py.File(tmp_path / "data.h5", "w") as handle:
        handle["group/descriptors"] = matrix
    with h5py.File(tmp_path / "links.h5", "w") as handle:
        handle["query"] = h5py.ExternalLink("data.h5", "/group/descriptors")
        handle["alias"] = h5py.SoftLink("/query")
    for mmap in (True, False):
        loaded = load_descriptors(tmp_path / "links.h5", mmap=mmap)
        np.testing.assert_array_equal(loaded, matrix)
    (tmp_path / "data.h5").unlink()
    with pytest.raises(
        ValueError,
        match=r"links.h5: 'query' is an external link to "
        r"'/group/descriptors' in data.h5, which cannot be opened",
    ):
        load_descriptors(tmp_path / "links.h5")


def test_issue11_pickled_per_query_lists_of_equal_length_are_not_ambiguous(oracle, tmp_path):
    lists = np.empty(4, dtype=object)
    lists[:] = [[0, 1], [1, 2], [2, 3], [3, 4]]  # two references each: pairs-like, but 1-D
    np.save(tmp_path / "lists.npy", lists, allow_pickle=True)
    expected = oracle.dense_ground_truth(
        [(q, r) for q, refs in enumerate(lists) for r in refs], 4, 5
    )
    gt = load_ground_truth(tmp_path / "lists.npy", 4, 5, allow_pickle=True)
    np.testing.assert_array_equal(gt.toarray(), expected)
