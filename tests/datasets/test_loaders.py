import math
import sys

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
