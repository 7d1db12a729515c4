"""Sequence scores over a speed range: at each length, every velocity the sequence can tell
apart, best over them.

At length ``L`` the velocities searched are ``v = e / (L - 1)`` for every integer ``e`` in
``[lo (L - 1), hi (L - 1)]`` (``{1.0}`` at ``L = 1``): one per end offset of the trajectory,
SeqSLAM's resolution. Candidate ``(i, j)`` scores, at each of them, the mean of ``S[i + k, j +
floor(ref_scale v k + 0.5)]`` over the sequence's offsets ``k`` whose two frames lie inside
the traverses, and keeps the best.

The trajectories share most of their terms, and a trajectory's *shape* (its cells relative to
its first one) recurs at other places, lengths and velocities. Each trajectory is cut in two
parts, each part in two, down to single cells, each cut where the parts reuse the most shapes
already summed; a shape's sum over the band is computed once, as the sum of its two parts'
sums (:class:`SpeedRangePlan` holds this graph: about 100 to 140 shapes for the 113
trajectories of lengths 1, 3, ..., 21 over (0.6, 1.6), against some 1700 terms summed one by
one), and every trajectory is one addition of two such sums, shifted. The sums are in
float64; each length takes the maximum over its trajectories of the sums and divides once
(the rounding of the mean is monotone, so that is the maximum of the means), except at the
cells near the traverses' ends, whose trajectories hold different numbers of terms. The
sweep's bands and the online localizer's single row go through :func:`speed_range_scores`,
so that they agree to the last bit. Its callers validate.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from ._sequences import check_velocities, sequence_offsets

# Float64 sums of shapes kept at once, in bytes: the rows of a band are scored in tiles of
# rows whose shapes' sums fit.
TILE_BYTES = 48 * 2**20


def check_speed_range(speed_range):
    """``(lo, hi)`` as two floats with ``0 < lo < hi < inf``."""
    try:
        if isinstance(speed_range, (str, bytes)):
            raise TypeError
        lo, hi = speed_range
    except (TypeError, ValueError):
        raise TypeError(
            f"speed_range must be a pair (lo, hi) of velocities, got {speed_range!r}"
        ) from None
    values = []
    for value in (lo, hi):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise TypeError(
                f"speed_range must be a pair (lo, hi) of real numbers, got {speed_range!r}"
            )
        values.append(float(value))
    lo, hi = values
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"speed_range must be finite, got ({lo!r}, {hi!r})")
    if lo <= 0:
        raise ValueError(f"speed_range must have lo > 0 (a velocity is positive), got lo = {lo!r}")
    if lo >= hi:
        raise ValueError(f"speed_range must have lo < hi, got ({lo!r}, {hi!r})")
    return lo, hi


# Giving both is ambiguous: a speed range chooses the velocities of every length itself.
BOTH_GIVEN = (
    "give velocities or speed_range, not both: speed_range=(lo, hi) chooses the velocities of "
    "every length"
)


def check_speed_setting(velocities, speed_range):
    """``(velocities, speed_range)`` of a sweep or a localizer: at most one of them given
    (``velocities`` None is straight sequences), each checked."""

    if speed_range is not None:
        if velocities is not None:
            raise ValueError(BOTH_GIVEN)
        speed_range = check_speed_range(speed_range)
    return check_velocities((1.0,) if velocities is None else velocities), speed_range


def speed_range_velocities(length, speed_range):
    """The velocities searched at ``length``: ``e / (L - 1)`` for every integer ``e`` with
    ``lo (L - 1) <= e <= hi (L - 1)`` (the products rounded to 9 decimals, so that ``0.7 x
    10`` counts 7), ``[1.0]`` at ``L = 1``, float64 and increasing.

    Examples
    --------
    >>> from skvprseq.engine._speed_range import speed_range_velocities
    >>> speed_range_velocities(5, (0.6, 1.6)).tolist()
    [0.75, 1.0, 1.25, 1.5]
    >>> speed_range_velocities(1, (0.6, 1.6)).tolist()
    [1.0]
    """
    length = int(length)
    if length == 1:
        return np.array([1.0])
    lo, hi = speed_range
    span = length - 1
    first = math.ceil(round(lo * span, 9))
    last = math.floor(round(hi * span, 9))
    return np.arange(first, last + 1, dtype=np.float64) / span


def _trajectory(length, alignment, slope, skew):
    """The cells ``(k, floor(slope k + 0.5) - skew k)`` of a trajectory, ``k`` increasing, and
    its reference steps."""
    first, last = sequence_offsets(length, alignment)
    offsets = np.arange(first, last + 1)
    steps = np.floor(slope * offsets + 0.5).astype(np.int64)
    return tuple(zip(offsets.tolist(), (steps - skew * offsets).tolist())), steps


@dataclass(frozen=True, eq=False)
class _Graph:
    """The shapes of a plan's trajectories in one band's coordinates (``skew``).

    ``nodes[n]`` is ``(left, left_anchor, right, right_anchor)``: shape ``n``'s sum at an
    anchor is its left half's sum at ``anchor + left_anchor`` plus its right half's at
    ``anchor + right_anchor`` (node 0 is the single cell: the band itself). ``lines[l]``
    lists the trajectories of length ``l`` as ``((node, anchor), ...)``, one part or two.
    ``boxes[n]`` is ``(row_lo, row_hi, col_lo, col_hi)``: the anchors, relative to a target
    cell, at which shape ``n`` is read, so that its sums are kept for exactly those.
    """

    nodes: list
    lines: list
    boxes: list


def _normal(cells):
    """A shape: ``cells`` relative to their first, and the first's place."""
    k0, c0 = cells[0]
    return tuple((k - k0, c - c0) for k, c in cells), (k0, c0)


def _new_shapes(shape, known, counted):
    """How many shapes summing ``shape`` by halves would add to ``known``."""
    if shape in known or shape in counted:
        return 0
    counted.add(shape)
    half = len(shape) // 2
    return (
        1
        + _new_shapes(_normal(shape[:half])[0], known, counted)
        + _new_shapes(_normal(shape[half:])[0], known, counted)
    )


def _split(cells, known):
    """Where to cut ``cells`` in two: where the two parts add the fewest new shapes (the
    shapes already summed are free), nearest the middle among those. Cuts within a quarter
    of the middle are tried, at most 9 of them: the graph is built in about ``n_lengths x
    L_max^2`` steps, not ``L_max^4``."""
    n_cells = len(cells)
    middle = n_cells // 2
    reach = min(4, n_cells // 4)
    best = None
    for cut in range(max(1, middle - reach), min(n_cells - 1, middle + reach) + 1):
        counted = set()
        cost = _new_shapes(_normal(cells[:cut])[0], known, counted)
        cost += _new_shapes(_normal(cells[cut:])[0], known, counted)
        key = (cost, abs(2 * cut - n_cells), cut)
        if best is None or key < best:
            best = key
    return best[2]


def _build_graph(trajectories):
    """The graph of :class:`_Graph`, the trajectories taken in order. Each shape is cut where
    its parts reuse the most shapes already summed, so the graph depends on the trajectories
    before it: a plan over a prefix of a grid's lengths cuts them as the whole grid's does."""
    shapes = {((0, 0),): 0}
    nodes = [None]

    def node(cells):
        shape, anchor = _normal(cells)
        found = shapes.get(shape)
        if found is None:
            cut = _split(shape, shapes)
            left, right = node(shape[:cut]), node(shape[cut:])
            found = shapes[shape] = len(nodes)
            nodes.append((*left, *right))
        return found, anchor

    lines = []
    for per_length in trajectories:
        parts = []
        for cells in per_length:
            if len(cells) == 1:
                parts.append((node(cells),))
            else:
                cut = _split(cells, shapes)
                parts.append((node(cells[:cut]), node(cells[cut:])))
        lines.append(tuple(parts))
    boxes = [None] * len(nodes)

    def use(index, row, col):
        box = boxes[index]
        if box is None:
            boxes[index] = (row, row, col, col)
        else:
            boxes[index] = (min(box[0], row), max(box[1], row), min(box[2], col), max(box[3], col))

    for per_length in lines:
        for parts in per_length:
            for index, (row, col) in parts:
                use(index, row, col)
    # A node's halves come before it: walking back, every user of a node is already boxed.
    for index in range(len(nodes) - 1, 0, -1):
        row_lo, row_hi, col_lo, col_hi = boxes[index]
        left, (lr, lc), right, (rr, rc) = nodes[index]
        for child, dr, dc in ((left, lr, lc), (right, rr, rc)):
            use(child, row_lo + dr, col_lo + dc)
            use(child, row_hi + dr, col_hi + dc)
    return _Graph(nodes, lines, boxes)


@dataclass(frozen=True, eq=False)
class SpeedRangePlan:
    """The trajectories of every length of a grid over a speed range, and the graph of their
    shared sums. Build it with :meth:`build`.

    It answers :attr:`query_reach` and :meth:`reach` as a
    :class:`~skvprseq.engine._sequences.SequencePlan` does, so that a band sized for one
    holds the terms of the other.
    """

    lengths: np.ndarray
    alignment: str
    speed_range: tuple
    ref_scale: float
    velocities: tuple  # per length, float64 arrays
    steps: tuple  # per length, int64 arrays (n_velocities, length)
    _graphs: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, lengths, alignment, speed_range, ref_scale=1.0):
        velocities, steps = [], []
        for length in lengths:
            found = speed_range_velocities(int(length), speed_range)
            if found.size == 0:
                lo, hi = speed_range
                raise ValueError(
                    f"speed_range=({lo:g}, {hi:g}) holds no velocity e / (L - 1) at length "
                    f"{int(length)} (no integer e between {lo * (length - 1):g} and "
                    f"{hi * (length - 1):g}): widen it to span 1 / (L - 1) at least"
                )
            first, last = sequence_offsets(int(length), alignment)
            offsets = np.arange(first, last + 1)
            slopes = float(ref_scale) * found
            velocities.append(found)
            steps.append(np.floor(slopes[:, None] * offsets[None, :] + 0.5).astype(np.int64))
        return cls(
            np.asarray(lengths, dtype=np.int64),
            alignment,
            tuple(float(v) for v in speed_range),
            float(ref_scale),
            tuple(velocities),
            tuple(steps),
        )

    @property
    def all_velocities(self):
        """Every velocity searched at some length, increasing."""
        return np.unique(np.concatenate(self.velocities))

    @property
    def query_reach(self):
        """``(behind, ahead)``: the query frames the longest sequence reaches back and ahead."""
        first, last = sequence_offsets(int(self.lengths[-1]), self.alignment)
        return int(max(0, -first)), int(max(0, last))

    def reach(self, skew):
        """``(left, right)``: how far the trajectories reach from their candidate's column in
        a band of ``skew`` (1: diagonals; 0: reference frames)."""
        drift = []
        for length, steps in zip(self.lengths, self.steps):
            first, last = sequence_offsets(int(length), self.alignment)
            drift.append((steps - skew * np.arange(first, last + 1)).ravel())
        drift = np.concatenate(drift)
        return int(max(0, -drift.min())), int(max(0, drift.max()))

    @property
    def step_range(self):
        """The smallest and largest reference step of any trajectory."""
        return (
            int(min(steps.min() for steps in self.steps)),
            int(max(steps.max() for steps in self.steps)),
        )

    def graph(self, skew):
        """The :class:`_Graph` of the band coordinates ``skew`` (built once per skew)."""
        graph = self._graphs.get(skew)
        if graph is None:
            trajectories = []
            for length, steps in zip(self.lengths, self.steps):
                first, last = sequence_offsets(int(length), self.alignment)
                offsets = np.arange(first, last + 1)
                trajectories.append(
                    [tuple(zip(offsets.tolist(), (row - skew * offsets).tolist())) for row in steps]
                )
            graph = self._graphs[skew] = _build_graph(trajectories)
        return graph


def _tile_rows(graph, n_rows, width):
    """Target rows per tile, so that the tile's float64 shape sums fit :data:`TILE_BYTES`."""
    per_row, fixed = 0, 0
    for box in graph.boxes[1:]:
        if box is None:
            continue
        columns = width + box[3] - box[2]
        per_row += columns
        fixed += (box[1] - box[0]) * columns
    per_row += 2 * width  # the running maximum and one trajectory's sum
    rows = (TILE_BYTES // 8 - fixed) // max(per_row, 1)
    return int(min(n_rows, max(8, rows)))


def _counts(steps, offsets, queries, references, n_query, n_reference):
    """Terms of each trajectory (rows of ``steps``, over ``offsets``) that lie inside both
    traverses, for candidates ``(queries, references)``: shape (n_trajectories, n_cells).

    The offsets are consecutive and the steps increase with them, so each traverse keeps an
    interval of the offsets: the count is the length of the two intervals' overlap.
    """
    first = int(offsets[0])
    n_offsets = len(offsets)
    # Positions (0 .. n_offsets - 1) whose query frame is inside the query traverse.
    query_lo = np.clip(-queries - first, 0, n_offsets)
    query_hi = np.clip(n_query - queries - first, 0, n_offsets)
    counts = np.empty((len(steps), len(queries)), dtype=np.int64)
    for row, trajectory in enumerate(steps):
        reference_lo = np.searchsorted(trajectory, -references, side="left")
        reference_hi = np.searchsorted(trajectory, n_reference - references, side="left")
        counts[row] = np.maximum(
            np.minimum(query_hi, reference_hi) - np.maximum(query_lo, reference_lo), 0
        )
    return counts


def speed_range_scores(band, first_row, n_rows, plan, margin, skew, frames):
    """Sequence scores of the band rows ``first_row : first_row + n_rows`` over a speed range.

    Parameters
    ----------
    band : ndarray of float32 (or float64), shape (n_band_rows, left + width + right)
        Frame similarities, ``band[a, u]`` the similarity of the query frame of row ``a`` to
        the reference ``skew * q + d0 - left + u`` (``q`` that query frame), 0 where that
        reference lies outside the reference traverse. Rows the trajectories reach beyond
        the band are outside the query traverse.
    first_row, n_rows : int
        The candidate rows.
    plan : SpeedRangePlan
    margin : (int, int)
        ``(left, right)``, at least ``plan.reach(skew)``.
    skew : {1, 0}
        The band's coordinates, as for :func:`~skvprseq.engine._sequences.band_scores`.
    frames : (int, int, int, int)
        ``(q0, d0, n_query, n_reference)``: candidate ``(a, t)`` is query ``q0 + a`` and
        reference ``skew * (q0 + a) + d0 + t``, and the traverses' lengths.

    Returns
    -------
    scores : ndarray of the band's dtype, shape (n_lengths, n_rows, width)
        The best over each length's velocities of the mean of the valid terms (terms
        outside a traverse are dropped; a candidate with none scores 0).
    """
    left, right = margin
    width = band.shape[1] - left - right
    graph = plan.graph(skew)
    q0, d0, n_query, n_reference = frames
    behind, ahead = plan.query_reach
    # Rows the trajectories reach outside the band read zeros (their terms are dropped).
    pad_top = max(0, behind - first_row)
    pad_bottom = max(0, first_row + n_rows + ahead - band.shape[0])
    if pad_top or pad_bottom:
        band = np.pad(band, ((pad_top, pad_bottom), (0, 0)))
        first_row += pad_top
    scores = np.empty((len(plan.lengths), n_rows, width), dtype=band.dtype)
    step_lo, step_hi = plan.step_range
    tile = _tile_rows(graph, n_rows, width)
    buffers = {}
    for t0 in range(0, n_rows, tile):
        rows = min(tile, n_rows - t0)
        values = _shape_sums(band, first_row + t0, left, rows, width, graph, buffers)

        def read(index, anchor, values=values, t0=t0, rows=rows):
            dr, dc = anchor
            if index == 0:
                r, c = first_row + t0 + dr, left + dc
                return band[r : r + rows, c : c + width]
            r0, _, c0, _ = graph.boxes[index]
            return values[index][dr - r0 : dr - r0 + rows, dc - c0 : dc - c0 + width]

        # The candidates some trajectory of which leaves a traverse: their own counts.
        queries = q0 + t0 + np.arange(rows)
        row_edge = (queries - behind < 0) | (queries + ahead >= n_query)
        first_reference = skew * queries + d0
        col_lo = np.clip(-step_lo - first_reference, 0, width)
        col_hi = np.clip(n_reference - step_hi - first_reference, 0, width)
        col_hi = np.where(row_edge, 0, np.maximum(col_hi, col_lo))
        col_lo = np.where(row_edge, 0, col_lo)
        edge = None
        if row_edge.any() or (col_lo > 0).any() or (col_hi < width).any():
            mask = np.ones((rows, width), dtype=bool)
            columns = np.arange(width)
            mask &= ~((columns >= col_lo[:, None]) & (columns < col_hi[:, None]))
            edge = np.nonzero(mask)
            edge_queries = queries[edge[0]]
            edge_references = first_reference[edge[0]] + edge[1]
        best = _buffer(buffers, "best", (rows, width))
        total = _buffer(buffers, "total", (rows, width))
        for index, (length, parts_of_length) in enumerate(zip(plan.lengths, graph.lines)):
            edge_best = None
            if edge is not None and len(edge[0]):
                first, last = sequence_offsets(int(length), plan.alignment)
                counts = _counts(
                    plan.steps[index],
                    np.arange(first, last + 1),
                    edge_queries,
                    edge_references,
                    n_query,
                    n_reference,
                )
            for number, parts in enumerate(parts_of_length):
                out = best if number == 0 else total
                if len(parts) == 1:
                    np.copyto(out, read(*parts[0]))
                else:
                    np.add(read(*parts[0]), read(*parts[1]), out=out, dtype=np.float64)
                if edge is not None and len(edge[0]):
                    mean = (out[edge] / np.maximum(counts[number], 1)).astype(band.dtype)
                    edge_best = mean if edge_best is None else np.maximum(edge_best, mean)
                if number:
                    np.maximum(best, total, out=best)
            np.divide(best, length, out=scores[index, t0 : t0 + rows], casting="same_kind")
            if edge_best is not None:
                scores[index, t0 : t0 + rows][edge] = edge_best
    return scores


def _buffer(buffers, key, shape):
    """A float64 array of ``shape`` kept across tiles (a view of the first tile's, after)."""
    array = buffers.get(key)
    if array is None:
        array = buffers[key] = np.empty(shape, dtype=np.float64)
    return array[: shape[0], : shape[1]]


def _shape_sums(band, row, left, rows, width, graph, buffers):
    """Each shape's sums at its anchors around the target rows ``row .. row + rows - 1``."""
    values = [None] * len(graph.nodes)
    for index in range(1, len(graph.nodes)):
        box = graph.boxes[index]
        if box is None:
            continue
        r0, r1, c0, c1 = box
        n_r, n_c = rows + r1 - r0, width + c1 - c0
        out = _buffer(buffers, index, (n_r, n_c))
        halves = []
        for child, (dr, dc) in (
            (graph.nodes[index][0], graph.nodes[index][1]),
            (graph.nodes[index][2], graph.nodes[index][3]),
        ):
            a, b = r0 + dr, c0 + dc
            if child == 0:
                halves.append(band[row + a : row + a + n_r, left + b : left + b + n_c])
            else:
                cr, _, cc, _ = graph.boxes[child]
                halves.append(values[child][a - cr : a - cr + n_r, b - cc : b - cc + n_c])
        np.add(halves[0], halves[1], out=out, dtype=np.float64)
        values[index] = out
    return values
