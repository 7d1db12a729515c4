"""The traverse pairs the benchmarks share: a drifting random walk (in memory or memory-mapped)
and the real Nordland pair of ``../shared``."""

import contextlib
import tempfile
from pathlib import Path

import numpy as np

NORDLAND = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "nordland"


def random_walk_pair(n_frames, n_features, seed=0, out=None):
    """A route whose descriptors drift smoothly, seen twice; the query is much noisier.

    Returns ``(query, reference)``, float32; ``out`` is an optional ``(reference, query)``
    pair of arrays to fill (e.g. memory maps), written block by block.
    """
    rng = np.random.default_rng(seed)
    if out is None:
        out = [np.empty((n_frames, n_features), dtype=np.float32) for _ in range(2)]
    reference, query = out
    position = np.zeros(n_features, dtype=np.float32)
    for start in range(0, n_frames, 4096):
        stop = min(start + 4096, n_frames)
        walk = position + np.cumsum(
            rng.standard_normal((stop - start, n_features), dtype=np.float32) * 0.35, axis=0
        )
        position = walk[-1]
        reference[start:stop] = np.maximum(walk, 0)
        noise = rng.standard_normal((stop - start, n_features), dtype=np.float32)
        query[start:stop] = reference[start:stop] + 3.0 * noise
    return query, reference


@contextlib.contextmanager
def memory_mapped_pair(n_frames, n_features, seed=1):
    """A random-walk pair written to ``.npy`` files in a temporary folder and opened
    memory-mapped (read-only): ``(query, reference)``, deleted on exit."""
    with tempfile.TemporaryDirectory() as folder:
        paths = [Path(folder) / "reference.npy", Path(folder) / "query.npy"]
        arrays = [
            np.lib.format.open_memmap(p, mode="w+", dtype=np.float32, shape=(n_frames, n_features))
            for p in paths
        ]
        random_walk_pair(n_frames, n_features, seed=seed, out=arrays)
        for array in arrays:
            array.flush()
        del arrays
        reference, query = (np.load(p, mmap_mode="r") for p in paths)
        try:
            yield query, reference
        finally:
            del query, reference


def nordland_pair(folder=NORDLAND):
    """The real Nordland pair, ``(query, reference)``: winter against summer, described by
    ``PatchNormalizedThumbnail``; None when ``folder`` has no ``summer/`` and ``winter/``."""
    import skvprseq as sv
    from skvprseq.datasets import load_image_folder

    folder = Path(folder)
    if not ((folder / "summer").is_dir() and (folder / "winter").is_dir()):
        return None
    describe = sv.PatchNormalizedThumbnail().fit_transform
    return tuple(describe(load_image_folder(folder / season)) for season in ("winter", "summer"))
