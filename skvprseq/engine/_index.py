"""Top-K single-frame matches of query frames inside a range of reference frames: exact, by
blocked float32 matrix products, or approximate, by a faiss index (the optional extra ``ann``).

Both return, for each query row, the indices of its ``k`` most similar reference frames in the
range, best first, ties to the smallest index (faiss: in faiss's order), ``-1`` where the range
holds fewer than ``k`` frames. A candidate search (:mod:`._candidates`) scores sequences only
where these matches vote.
"""

import numpy as np

from .._optional import import_optional
from .._validation import check_finite
from ._similarity import degenerate_rows, prepare_pair, read_rows, unit_rows

INDEXES = ("exact", "faiss")

# Frame similarities per matrix product of the exact index: the product of a tile of query
# rows with a block of reference rows is the index's working memory.
INDEX_BYTES = 32 * 2**20
# Query rows per tile: every tile reads the range's references once, so a large tile reads
# them rarely; the reference block then narrows to keep the product within INDEX_BYTES.
TILE_ROWS = 4096


def merge_top_k(best_scores, best_index, block, first, k, bound=None):
    """The ``k`` best of ``best_*`` (each row sorted, best first) and of ``block`` (the
    similarities of the same rows to the references ``first, first + 1, ...``), in place.

    A block's entry can enter a row's top-K only when it beats the row's current ``k``-th
    score (a later reference loses ties, so strictly) and reaches ``bound`` (a floor below
    the row's final ``k``-th score, when known): one pass over the block's row maxima skips
    the rows it holds nothing for, one more finds the few entries that pass. Where more than
    ``k`` pass in a row, only the block's own ``k`` best of them (ties included) are sorted
    with the row's current ones, by score and then index.
    """
    n_rows, width = block.shape
    threshold = np.nextafter(best_scores[:, -1], np.float32(np.inf))
    if bound is not None:
        threshold = np.maximum(threshold, bound)
    live = np.flatnonzero(block.max(axis=1) >= threshold)
    if live.size == 0:
        return
    part = block[live] if live.size < n_rows else block
    passing = part >= threshold[live, None]
    # Rows where much of the block passes (rows still filling) take the block's own k-th
    # best as their threshold first, a few rows at a time (the partition's copy stays in
    # cache).
    dense = np.flatnonzero(np.count_nonzero(passing, axis=1) > max(k, width // 8))
    for start in range(0, len(dense) if width > k else 0, 256):
        some = dense[start : start + 256]
        block_kth = np.partition(part[some], width - k, axis=1)[:, width - k]
        threshold[live[some]] = np.maximum(threshold[live[some]], block_kth)
        passing[some] = part[some] >= threshold[live[some], None]
    rows, columns = np.divmod(np.flatnonzero(passing), width)
    values = part[rows, columns]
    rows = live[rows]  # ascending, as flatnonzero found them
    counts = np.bincount(rows, minlength=n_rows)
    if counts.max() > k:
        # The k-th best new entry of each crowded row, from the passing entries alone.
        crowded = counts > k
        position = np.arange(rows.size) - np.repeat(np.cumsum(counts) - counts, counts)
        keep = ~crowded[rows]
        local = (np.cumsum(crowded) - 1)[rows[~keep]]
        padded = np.full((int(crowded.sum()), int(counts.max())), -np.inf, dtype=np.float32)
        padded[local, position[~keep]] = values[~keep]
        extra = padded.shape[1]
        kth = np.partition(padded, extra - k, axis=1)[:, extra - k]
        keep[~keep] = values[~keep] >= kth[local]
        rows, columns, values = rows[keep], columns[keep], values[keep]
        counts = np.bincount(rows, minlength=n_rows)
    # Only the rows that gained an entry are sorted again.
    touched = np.flatnonzero(counts)
    counts = counts[touched]
    local = np.repeat(np.arange(len(touched)), counts)
    position = np.arange(rows.size) - np.repeat(np.cumsum(counts) - counts, counts)
    extra = int(counts.max())
    scores = np.full((len(touched), k + extra), -np.inf, dtype=np.float32)
    index = np.full((len(touched), k + extra), np.iinfo(np.int64).max, dtype=np.int64)
    scores[:, :k] = best_scores[touched]
    index[:, :k] = np.where(best_index[touched] < 0, index[:, :k], best_index[touched])
    scores[local, k + position] = values
    index[local, k + position] = first + columns
    order = np.lexsort((index, -scores), axis=-1)[:, :k]
    kept = np.take_along_axis(scores, order, axis=1)
    best_scores[touched] = kept
    best_index[touched] = np.where(kept == -np.inf, -1, np.take_along_axis(index, order, axis=1))


class ExactIndex:
    """Exact top-K matches of descriptor rows by blocked float32 products.

    The references of the range searched are read (from memory or a memory map) one block
    at a time, once per tile of query rows, checked for NaN and inf, and compared by the
    sweep's arithmetic (:func:`prepare_pair`): cosine of unit rows, or negative Euclidean
    distance. ``on_rows(name, start, rows)`` sees every block read (degenerate frames).
    With ``cache=True`` the prepared cosine blocks are kept between searches (a localizer
    searches the same references at every global step).
    """

    def __init__(self, reference, metric, *, on_rows=None, cache=False):
        self.reference, self.metric, self.on_rows = reference, metric, on_rows
        self.n_reference = len(reference)
        self.cache = {} if cache else None

    def _references(self, start, stop):
        key = (start, stop)
        if self.cache is not None and key in self.cache:
            return self.cache[key]
        rows = read_rows(self.reference, start, stop)
        check_finite(rows, "reference", row_offset=start)
        if self.on_rows is not None:
            self.on_rows("reference", start, rows)
        prepared = unit_rows(rows) if self.metric == "cosine" else rows
        if self.cache is not None:
            self.cache[key] = prepared
        return prepared

    def search(self, query_rows, k, lo=0, hi=None):
        """Indices ``(n, k)`` int64 and similarities ``(n, k)`` float32 of the ``k`` best
        references in ``lo .. hi - 1`` of each row of ``query_rows`` (as read), best first."""
        hi = self.n_reference if hi is None else hi
        n_rows = len(query_rows)
        best_index = np.full((n_rows, k), -1, dtype=np.int64)
        best_scores = np.full((n_rows, k), -np.inf, dtype=np.float32)
        for t0 in range(0, n_rows, TILE_ROWS):
            tile = query_rows[t0 : t0 + TILE_ROWS]
            unit = unit_rows(tile) if self.metric == "cosine" else None
            # At least k + 1 references per block: the first block then fills every row.
            width = max(k + 1, INDEX_BYTES // (4 * len(tile)))
            if self.cache is not None:
                width = max(width, 8192)  # cached blocks keep their edges between searches
            bound = self._bound(tile, unit, k, lo, hi, width)
            for r0 in range(lo, hi, width):
                r1 = min(r0 + width, hi)
                references = self._references(r0, r1)
                if unit is not None:
                    block = unit @ references.T
                else:
                    block = prepare_pair(tile, references, "euclidean", canonical=None).similarity()
                merge_top_k(
                    best_scores[t0 : t0 + len(tile)],
                    best_index[t0 : t0 + len(tile)],
                    block,
                    r0,
                    k,
                    bound,
                )
        return best_index, best_scores

    def _bound(self, tile, unit, k, lo, hi, width):
        """A floor under each row's final ``k``-th score, from one block of references spread
        evenly over the range (its ``k``-th best, lowered by a margin for the rounding of
        another product): without it, the blocks before a row's true place would each
        improve its top-K, and be sorted, again and again. None for ranges of a few blocks."""
        if hi - lo < 4 * width or width <= k:
            return None
        sample = np.linspace(lo, hi - 1, width).astype(np.int64)
        rows = read_rows(self.reference[sample], 0, width)
        check_finite(rows, "reference")
        if unit is not None:
            block = unit @ unit_rows(rows).T
        else:
            block = prepare_pair(tile, rows, "euclidean", canonical=None).similarity()
        kth = np.partition(block, width - k, axis=1)[:, width - k]
        return kth - np.float32(2**-12) * np.maximum(np.abs(kth), 1)


class PrecomputedIndex:
    """Exact top-K matches read from a precomputed similarity matrix, a block of columns at a
    time."""

    def __init__(self, similarity):
        self.similarity = similarity
        self.n_reference = similarity.shape[1]

    def search(self, frames, k, lo=0, hi=None):
        """As :meth:`ExactIndex.search`, for the query frames ``frames`` (row indices)."""
        hi = self.n_reference if hi is None else hi
        frames = np.asarray(frames)
        best_index = np.full((len(frames), k), -1, dtype=np.int64)
        best_scores = np.full((len(frames), k), -np.inf, dtype=np.float32)
        width = max(k + 1, INDEX_BYTES // (4 * max(1, len(frames))))
        for r0 in range(lo, hi, width):
            r1 = min(r0 + width, hi)
            block = np.asarray(self.similarity[frames, r0:r1], dtype=np.float32)
            check_finite(block, "similarity")
            merge_top_k(best_scores, best_index, block, r0, k)
        return best_index, best_scores


# The faiss parameters a user may set, with their defaults: an HNSW graph (no training, good
# recall at small k) unless a factory string says otherwise.
FAISS_DEFAULTS = {"factory": "HNSW32,Flat", "efSearch": None}


def check_index_params(index, index_params):
    """``index_params`` as a dict: only for ``index="faiss"``, with a string ``factory`` (a
    faiss ``index_factory`` description) and search parameters faiss's ``ParameterSpace``
    knows (``nprobe``, ``efSearch``, ...)."""
    if index_params is None:
        return {}
    if index != "faiss":
        raise ValueError(
            f"index_params sets the parameters of index='faiss', got index={index!r}; "
            "the exact index has none"
        )
    if not isinstance(index_params, dict):
        raise TypeError(f"index_params must be a dict, got {type(index_params).__name__}")
    factory = index_params.get("factory", FAISS_DEFAULTS["factory"])
    if not isinstance(factory, str):
        raise TypeError(f"index_params['factory'] must be a faiss factory string, got {factory!r}")
    return dict(index_params)


def import_faiss():
    """faiss, or an ImportError naming the extra that installs it."""
    return import_optional("faiss", "index='faiss'")


class FaissIndex:
    """Approximate top-K matches from a faiss index over every reference frame.

    Built once (reading the references a block at a time: unit rows and inner products for
    the cosine, raw rows and L2 distances for the Euclidean metric); a localizer keeps it
    between steps. A search inside a range of references passes faiss an ``IDSelectorRange``.
    """

    def __init__(self, reference, metric, params=None, *, on_rows=None, block_rows=65536):
        faiss = import_faiss()
        params = dict(params or {})
        factory = params.pop("factory", FAISS_DEFAULTS["factory"])
        self.metric, self.n_reference = metric, len(reference)
        n_features = reference.shape[1]
        kind = faiss.METRIC_INNER_PRODUCT if metric == "cosine" else faiss.METRIC_L2
        self.index = faiss.index_factory(n_features, factory, kind)
        blocks = []
        for start in range(0, self.n_reference, block_rows):
            rows = read_rows(reference, start, min(start + block_rows, self.n_reference))
            check_finite(rows, "reference", row_offset=start)
            if on_rows is not None:
                on_rows("reference", start, rows)
            blocks.append(self._prepare(rows))
        if not self.index.is_trained:
            # One copy for training (IVF, PQ); a flat or graph index needs none.
            self.index.train(np.concatenate(blocks))
        for block in blocks:
            self.index.add(block)
        self.search_params = {name: value for name, value in params.items() if value is not None}
        if self.search_params:
            text = ",".join(f"{name}={value}" for name, value in self.search_params.items())
            faiss.ParameterSpace().set_index_parameters(self.index, text)

    def _prepare(self, rows):
        if self.metric == "cosine":
            return np.ascontiguousarray(unit_rows(rows))
        return np.ascontiguousarray(rows, dtype=np.float32)

    def search(self, query_rows, k, lo=0, hi=None):
        """As :meth:`ExactIndex.search`, approximately (faiss's order among near ties)."""
        faiss = import_faiss()
        hi = self.n_reference if hi is None else hi
        queries = self._prepare(query_rows)
        base = faiss.downcast_index(self.index)
        selector = None if (lo, hi) == (0, self.n_reference) else faiss.IDSelectorRange(lo, hi)
        # Search parameters passed with a call replace the index's own: copy them over.
        if isinstance(base, faiss.IndexHNSW):
            # A graph search keeps efSearch candidates: at least 2 k, or it misses matches.
            ef = self.search_params.get("efSearch") or max(base.hnsw.efSearch, 2 * k)
            parameters = faiss.SearchParametersHNSW(efSearch=int(ef))
        elif isinstance(base, faiss.IndexIVF):
            parameters = faiss.SearchParametersIVF(nprobe=base.nprobe)
        else:
            parameters = faiss.SearchParameters()
        if selector is not None:
            parameters.sel = selector
        distances, index = self.index.search(queries, k, params=parameters)
        scores = distances.astype(np.float32)
        if self.metric == "euclidean":
            scores = -np.sqrt(np.maximum(scores, 0))
        scores[index < 0] = -np.inf
        return index.astype(np.int64), scores


def degenerate_collector(found):
    """An ``on_rows`` callback recording the constant rows met in ``found[name]`` (a set)."""

    def on_rows(name, start, rows):
        blank = np.flatnonzero(degenerate_rows(rows))
        if blank.size:
            found[name].update((blank + start).tolist())

    return on_rows
