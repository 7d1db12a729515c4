"""``--descriptor SPEC`` and the descriptor cache on folders of images made here: the feature
count printed, the descriptors against the estimators and a plain flattening, a second run
read from the cache, a corrupted entry described again."""

import json

import numpy as np
import pytest

from skvprseq.cli import main
from skvprseq.datasets import HOGDescriptor, PatchNormalizedThumbnail, load_image_folder

Image = pytest.importorskip("PIL.Image")

N_FRAMES, SIDE = 40, 8


def _folder(path, images):
    path.mkdir()
    for index, image in enumerate(images):
        Image.fromarray(image).save(path / f"{index:03d}.png")
    return path


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A route of 8 x 8 gray frames (an event camera's size) and a noisy second traverse."""
    root = tmp_path_factory.mktemp("images")
    rng = np.random.default_rng(0)
    places = rng.integers(0, 256, (N_FRAMES, SIDE, SIDE))
    noisy = np.clip(places + rng.normal(0, 20, places.shape), 0, 255)
    reference = _folder(root / "reference", places.astype(np.uint8))
    query = _folder(root / "query", noisy.astype(np.uint8))
    return query, reference


def run(args, capsys):
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def sweep(folders, out, *extra):
    query, reference = folders
    return [
        "sweep",
        "--query-images", query,
        "--reference-images", reference,
        "--tolerance", 1,
        "--chunk-size", 10,
        "--step", 5,
        "--lengths", "1,3",
        "--no-progress",
        "--out", out,
        *extra,
    ]  # fmt: skip


def _entries(cache):
    return sorted(cache.glob("*.npz"))


def test_raw_gives_the_pixels_and_the_second_run_reads_the_cache(folders, tmp_path, capsys):
    status, out, _ = run(sweep(folders, tmp_path / "first", "--descriptor", "raw"), capsys)
    assert status == 0
    assert f"query: {N_FRAMES} images of 8x8, raw: 64 features, described, kept in the cache" in out
    assert "images described by raw (64 features)" in out
    record = json.loads((tmp_path / "first" / "vpr_metrics.json").read_text())
    assert record["descriptor"] == "images described by raw (64 features)"
    cache = tmp_path / "skvprseq-cache"
    entries = _entries(cache)
    assert len(entries) == 2
    with np.load(entries[0]) as stored, np.load(entries[1]) as other:
        flat = {
            name: load_image_folder(folder).reshape(N_FRAMES, -1).astype(np.float32)
            for name, folder in zip(("query", "reference"), folders)
        }
        for descriptors in (stored["descriptors"], other["descriptors"]):
            assert any(np.array_equal(descriptors, plain) for plain in flat.values())
    first = np.load(tmp_path / "first" / "sweep.npz")["recall"]
    mtimes = [entry.stat().st_mtime_ns for entry in entries]

    status, out, _ = run(sweep(folders, tmp_path / "second", "--descriptor", "raw"), capsys)
    assert status == 0
    assert out.count("read from the cache") == 2
    assert "described, kept" not in out
    assert [entry.stat().st_mtime_ns for entry in _entries(cache)] == mtimes
    np.testing.assert_array_equal(np.load(tmp_path / "second" / "sweep.npz")["recall"], first)


def test_the_thumbnail_parameters_and_hog_reach_the_estimators(folders, tmp_path, capsys):
    cache = tmp_path / "cache"
    spec = "thumbnail:size=8x16,patch=4"
    status, out, _ = run(
        sweep(folders, tmp_path / "t", "--descriptor", spec, "--cache", cache), capsys
    )
    assert status == 0
    assert f"{spec}: 128 features" in out
    # The 8 x 8 frames are smaller than the 8 x 16 thumbnail: the user is told.
    assert "upsampled; --descriptor raw describes them by their 64 pixels" in out
    expected = PatchNormalizedThumbnail((8, 16), patch_size=4).fit_transform(
        load_image_folder(folders[0])
    )
    stored = [np.load(entry)["descriptors"] for entry in _entries(cache)]
    assert any(np.array_equal(descriptors, expected) for descriptors in stored)

    status, out, _ = run(
        sweep(folders, tmp_path / "h", "--descriptor", "hog:size=16x16,cell=4,block=2"), capsys
    )
    assert status == 0
    hog = HOGDescriptor((16, 16), pixels_per_cell=(4, 4), cells_per_block=(2, 2))
    n_features = hog.fit_transform(load_image_folder(folders[0])).shape[1]
    assert f"hog:size=16x16,cell=4,block=2,orientations=9: {n_features} features" in out


def test_a_changed_file_or_descriptor_misses_the_cache(folders, tmp_path_factory, capsys):
    root = tmp_path_factory.mktemp("changed")
    query = _folder(
        root / "query", [np.asarray(Image.open(f)) for f in sorted(folders[0].iterdir())]
    )
    pair = (query, folders[1])
    cache = root / "cache"
    assert run(sweep(pair, root / "a", "--cache", cache, "--descriptor", "raw"), capsys)[0] == 0
    image = np.asarray(Image.open(query / "000.png")).copy()
    image[0, 0] ^= 255
    Image.fromarray(image).save(query / "000.png")
    status, out, _ = run(sweep(pair, root / "b", "--cache", cache, "--descriptor", "raw"), capsys)
    assert status == 0
    assert "query: 40 images of 8x8, raw: 64 features, described, kept" in out
    assert "reference: 40 images of 8x8, raw: 64 features, read from the cache" in out
    status, out, _ = run(
        sweep(pair, root / "c", "--cache", cache, "--descriptor", "thumbnail"), capsys
    )
    assert out.count("described, kept") == 2
    assert len(_entries(cache)) == 5


def test_a_corrupted_entry_is_described_again_with_a_warning(folders, tmp_path, capsys):
    cache = tmp_path / "cache"
    assert (
        run(sweep(folders, tmp_path / "a", "--cache", cache, "--descriptor", "raw"), capsys)[0] == 0
    )
    first = np.load(tmp_path / "a" / "sweep.npz")["recall"]
    entries = _entries(cache)
    # One entry truncated, the other with its descriptors changed but its checksum kept.
    entries[0].write_bytes(entries[0].read_bytes()[:100])
    with np.load(entries[1]) as data:
        fields = dict(data)
    fields["descriptors"] = fields["descriptors"] + 1
    np.savez(entries[1], **fields)
    status, out, err = run(
        sweep(folders, tmp_path / "b", "--cache", cache, "--descriptor", "raw"), capsys
    )
    assert status == 0
    assert err.count("skvprseq: warning: the descriptor cache entry") == 2
    assert "cannot be read" in err and "do not match their checksum" in err
    assert out.count("described, kept in the cache") == 2
    np.testing.assert_array_equal(np.load(tmp_path / "b" / "sweep.npz")["recall"], first)
    # The entries were replaced by good ones: the third run reads them.
    status, out, err = run(
        sweep(folders, tmp_path / "c", "--cache", cache, "--descriptor", "raw"), capsys
    )
    assert out.count("read from the cache") == 2 and "warning" not in err


@pytest.mark.parametrize(
    ("spec", "part"),
    [
        ("thumb", "unknown kind 'thumb'"),
        ("thumbnail:size=32by64", "size='32by64' is not HxW"),
        ("thumbnail:patch=0", "patch='0' is not a positive integer"),
        ("thumbnail:size=30x64", "size=30x64 must be a multiple of patch=4 on both sides"),
        ("thumbnail:colour=1", "unknown parameter 'colour' of thumbnail; it takes size, patch"),
        ("thumbnail:patch=2,patch=4", "patch is given twice"),
        ("thumbnail:size", "'size' is not NAME=VALUE"),
        ("raw:size=8x8", "raw takes no parameters"),
        ("hog:size=8x8", "size=8x8 must hold at least one block of block=2 cells of cell=16"),
    ],
)
def test_a_bad_spec_is_a_usage_error_naming_the_part(spec, part, tmp_path, capsys):
    status, _, err = run(["evaluate", "--descriptor", spec, "--out", tmp_path / "o"], capsys)
    assert status == 2
    assert f"argument --descriptor: descriptor {spec!r}: {part}" in err
    assert not (tmp_path / "o").exists()


def test_descriptor_with_descriptor_files_is_refused(tmp_path, capsys):
    np.save(tmp_path / "q.npy", np.ones((30, 4), np.float32))
    args = ["localize", "--query", tmp_path / "q.npy", "--reference", tmp_path / "q.npy"]
    status, _, err = run([*args, "--length", 1, "--window", 5, "--descriptor", "raw"], capsys)
    assert status == 1
    assert "--descriptor describes folders of images, but --query is a file" in err


def test_the_localize_line_of_saved_models_keeps_the_descriptor(tmp_path):
    from types import SimpleNamespace

    from skvprseq.cli._main import build_parser
    from skvprseq.cli._models import localize_command

    args = build_parser().parse_args(
        [
            "evaluate",
            "--query-images",
            "q",
            "--reference-images",
            "r",
            "--tolerance",
            "1",
            "--target-recall",
            "0.7",
            "--descriptor",
            "thumbnail:patch=8",
            "--cache",
            "c",
        ]
    )
    import numpy as np

    chunks = SimpleNamespace(reference_size=25, query_size=25)
    report = SimpleNamespace(
        matching={"windows": "linear"},
        sweep=SimpleNamespace(chunks=chunks),
        query_start=np.array([40, 41, 42]),
    )
    line, note = localize_command(args, tmp_path / "m", report)
    assert note is None
    assert line.endswith("--query-frames 40:67")
    assert "--query-images q --reference-images r" in line
    assert "--descriptor thumbnail:size=32x64,patch=8 --cache c --window 25" in line
    # The line parses as a localize command with the same descriptor.
    parsed = build_parser().parse_args(line.split()[1:])
    assert parsed.descriptor == args.descriptor
