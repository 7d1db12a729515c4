"""Text tables and ground-truth files."""

import numpy as np
import pytest
import scipy.io

from skvprseq.datasets import load_ground_truth, load_positions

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


# Tables, GPS values, MATLAB vectors, extensions, order, HDF5 links.


def test_tab_separated_tables_load(oracle, tmp_path):
    (tmp_path / "pairs.txt").write_text(
        "query\treference\n" + "".join(f"{q}\t{r}\n" for q, r in PAIRS)
    )
    np.testing.assert_array_equal(
        load_ground_truth(tmp_path / "pairs.txt", 4, 5).toarray(),
        oracle.dense_ground_truth(PAIRS, 4, 5),
    )
    (tmp_path / "xy.txt").write_text("x\ty\n1.5\t2\n3 \t 4\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "xy.txt"), [[1.5, 2], [3, 4]])


def test_pickled_per_query_lists_of_equal_length_are_not_ambiguous(oracle, tmp_path):
    lists = np.empty(4, dtype=object)
    lists[:] = [[0, 1], [1, 2], [2, 3], [3, 4]]  # two references each: pairs-like, but 1-D
    np.save(tmp_path / "lists.npy", lists, allow_pickle=True)
    expected = oracle.dense_ground_truth(
        [(q, r) for q, refs in enumerate(lists) for r in refs], 4, 5
    )
    gt = load_ground_truth(tmp_path / "lists.npy", 4, 5, allow_pickle=True)
    np.testing.assert_array_equal(gt.toarray(), expected)


# Ground truth read by its header, sparse matrices as matrices.


@pytest.mark.parametrize(
    "header", ["reference,query", "Reference, Query", "ref,query", "query,reference"]
)
def test_ground_truth_tables_honour_their_header(oracle, tmp_path, header):
    expected = oracle.dense_ground_truth(PAIRS, 4, 5)
    pairs = np.array(PAIRS)
    if header.lower().replace(" ", "").startswith("ref"):
        pairs = pairs[:, ::-1]
    path = tmp_path / "gt.csv"
    np.savetxt(path, pairs, fmt="%d", delimiter=",", header=header, comments="")
    np.testing.assert_array_equal(load_ground_truth(path, 4, 5).toarray(), expected)


def test_ground_truth_tables_with_other_headers_are_refused(tmp_path):
    path = tmp_path / "gt.csv"
    np.savetxt(path, np.array(PAIRS), fmt="%d", delimiter=",", header="a,b", comments="")
    with pytest.raises(ValueError, match=r"gt.csv: the header \['a', 'b'\] names no query"):
        load_ground_truth(path, 4, 5)


def test_a_sparse_mat_of_ground_truth_is_read_as_a_matrix(oracle, tmp_path):
    import scipy.sparse as sp

    expected = oracle.dense_ground_truth(PAIRS, 4, 5)
    scipy.io.savemat(tmp_path / "gt.mat", {"gt": sp.csc_array(expected.astype(float))})
    np.testing.assert_array_equal(load_ground_truth(tmp_path / "gt.mat", 4, 5).toarray(), expected)
