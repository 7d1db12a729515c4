"""One candidate search fanned out over a ``dask.distributed`` client: its blocks of query frames
run on the workers, which memory-map the descriptors from the files they came from. Callers
validate.

The descriptors travel as file paths, never as arrays: a worker opens each ``.npy`` file
memory-mapped and reads only the rows its block needs. A block is computed by the same
function, on the same frames, as in this process, so the results are equal; a block lost with
its worker is computed again by Dask (each task may be retried).
"""

import os

import numpy as np

from .._optional import import_optional
from ._candidates import (
    DescriptorPairs,
    PrecomputedPairs,
    block_matches,
    candidate_block,
    frame_blocks,
    groups_of,
    pairs_of,
)

# Tries of a block whose worker was lost, after the first.
RETRIES = 3


def memory_map_path(array, name):
    """The ``.npy`` file that ``array`` is the whole memory map of, or a ValueError saying how
    to pass it: a worker opens the path, so the array must be exactly what ``np.load(path,
    mmap_mode="r")`` gives (not a slice or a copy of it)."""
    how = (
        "save it with np.save and pass np.load(path, mmap_mode='r'), on a path every worker "
        "can read"
    )
    if not isinstance(array, np.memmap) or getattr(array, "filename", None) is None:
        raise ValueError(
            f"with a client, {name} must be a memory map of a .npy file (the workers read "
            f"the file, not an array sent to them), got {type(array).__name__}: {how}"
        )
    path = os.fspath(array.filename)
    try:
        whole = np.load(path, mmap_mode="r")
    except (OSError, ValueError) as error:
        raise ValueError(f"with a client, {name} must be a memory-mapped .npy file: {how}") from (
            error
        )
    base = np.frombuffer(array._mmap, dtype=np.uint8) if array._mmap is not None else None
    same = (
        whole.shape == array.shape
        and whole.dtype == array.dtype
        and array.flags.c_contiguous
        and base is not None
        and array.ctypes.data - base.ctypes.data == whole.offset
    )
    if not same:
        raise ValueError(
            f"with a client, {name} must be a whole memory-mapped .npy file, not a slice or a "
            f"view of one ({path}): {how}"
        )
    return path


def remote_sources(query, reference, similarity, metric):
    """``(kind, paths, metric)``: what a worker opens to read the pair's similarities, from
    the arrays as the user passed them (checked: whole memory maps of ``.npy`` files)."""
    if similarity is None:
        paths = (memory_map_path(query, "query"), memory_map_path(reference, "reference"))
        return "descriptors", paths, metric
    return "similarity", (memory_map_path(similarity, "similarity"),), None


def _open(kind, paths, metric):
    arrays = [np.load(path, mmap_mode="r") for path in paths]
    if kind == "descriptors":
        return DescriptorPairs(*arrays, metric)
    return PrecomputedPairs(*arrays)


def remote_block(kind, paths, metric, setup, queries, ground_truth, lo, hi, matched):
    """A block on a worker: the files opened memory-mapped, then :func:`candidate_block`."""
    return candidate_block(
        _open(kind, paths, metric), setup, queries, ground_truth, lo, hi, matched=matched
    )


def distributed_search(client, sources, source, ground_truth, chunks, setup, finished):
    """``(correct, confidence, rank, degenerate)`` of a candidate search whose blocks run over
    ``client``, on the files ``sources`` (:func:`remote_sources`) of the similarity
    ``source``; ``finished(n)`` is told of the query frames each block completes."""
    as_completed = import_optional("distributed", "client=").as_completed

    from ._candidates import assemble

    kind, paths, metric = sources
    # A faiss index is built once, here, and its matches travel with the blocks; the exact
    # matches are found on the workers, each block reading the references once.
    index = pairs_of(source).index(setup) if setup.index == "faiss" else None
    driver = pairs_of(source) if index is not None else None
    futures, members_of = [], {}
    for lo, members, frames in groups_of(chunks):
        hi = lo + chunks.reference_size
        for queries in frame_blocks(frames, setup.block_frames):
            matched = None
            if index is not None:
                matched = block_matches(driver, setup, queries, lo, hi, index=index)
            future = client.submit(
                remote_block,
                kind,
                paths,
                metric,
                setup,
                queries,
                ground_truth[queries],
                lo,
                hi,
                matched,
                pure=False,
                retries=RETRIES,
            )
            futures.append(future)
            members_of[future.key] = members

    def outcomes():
        for future in as_completed(futures):
            yield members_of[future.key], future.result()
            future.release()

    degenerate = {"query": set(), "reference": set()}

    def with_degenerate():
        for members, outcome in outcomes():
            for name, frames in outcome.degenerate.items():
                degenerate[name].update(frames)
            yield members, outcome

    correct, confidence, rank = assemble(with_degenerate(), chunks, setup, finished)
    if driver is not None:
        for name, frames in driver.degenerate.items():
            degenerate[name].update(frames)
    return correct, confidence, rank, degenerate
