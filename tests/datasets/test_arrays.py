"""Descriptor and array files: .npy, .npz, .mat (v5 and v7.3) and HDF5."""

import io
import pickle
import sys

import h5py
import numpy as np
import pytest
import scipy.io

from skvprseq.datasets import load_descriptors, load_ground_truth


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


# A pickle renamed .npz must not run, even with allow_pickle=True.


class _Payload:
    """Unpickling it creates a file: proof that the pickle's code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_pickle_renamed_npz_is_refused_unread(tmp_path):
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


@pytest.mark.parametrize("vector", [np.arange(5.0), np.arange(5.0)[:, None]])
def test_a_matlab_vector_is_not_one_frame(tmp_path, vector):
    scipy.io.savemat(tmp_path / "v5.mat", {"d": vector})
    _write_matlab_v73(tmp_path / "v73.mat", {"d": np.atleast_2d(vector)})
    for name in ("v5.mat", "v73.mat"):
        with pytest.raises(ValueError, match=f"{name}: .* got a MATLAB vector of shape"):
            load_descriptors(tmp_path / name)


def test_hdf5_external_links_are_followed(tmp_path, matrix):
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


# Corrupt or foreign files fail in one named line.


def _zip_of(path, members):
    import zipfile

    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def _npy_bytes(array):
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def test_a_flipped_byte_in_a_descriptor_npz_is_named(tmp_path, matrix):
    path = tmp_path / "query.npz"
    np.savez(path, descriptors=matrix)
    data = bytearray(path.read_bytes())
    offset = data.find(matrix.tobytes())
    data[offset + 5] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"query.npz.*CRC"):
        load_descriptors(path)


def test_a_non_array_member_in_a_descriptor_npz_is_named(tmp_path, matrix):
    path = tmp_path / "query.npz"
    _zip_of(path, {"descriptors": _npy_bytes(matrix)})
    with pytest.raises(ValueError, match=r"query.npz holds 'descriptors', which is not an array"):
        load_descriptors(path)


def test_an_unknown_zip_method_in_a_descriptor_npz_is_named(tmp_path, matrix):
    path = tmp_path / "query.npz"
    np.savez(path, descriptors=matrix)
    data = bytearray(path.read_bytes())
    for signature, offset in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        start = data.find(signature)
        data[start + offset : start + offset + 2] = (99).to_bytes(2, "little")
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"query.npz.*compression method"):
        load_descriptors(path)


def test_an_npy_header_larger_than_its_data_is_refused_unallocated(tmp_path):
    header = io.BytesIO()
    # A header that claims 80 TB of data, followed by none.
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**7, 10**6)}
    )
    header = np.lib.format.magic(1, 0) + header.getvalue()
    path = tmp_path / "query.npz"
    _zip_of(path, {"descriptors.npy": header})
    with pytest.raises(ValueError, match=r"query.npz: 'descriptors' .*bytes"):
        load_descriptors(path)


def test_a_sparse_mat_is_named(tmp_path):
    import scipy.sparse as sp

    path = tmp_path / "features.mat"
    scipy.io.savemat(path, {"Q": sp.csc_array(np.eye(4))})
    with pytest.raises(TypeError, match=r"features.mat: 'Q' is a sparse matrix"):
        load_descriptors(path)
