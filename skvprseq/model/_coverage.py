"""The coverage promise: the cheapest setting whose lower confidence bound of Sects %, which
respects overlapping chunks, reaches the coverage asked on the calibration part as a whole and
on each of its stretches.

Consecutive chunks share most of their frames (75-frame windows every 5 frames share 70), so
the calibration chunks are not independent draws: 170 of them hold about 12 disjoint windows.
A moving-block bootstrap (Kunsch 1989; Lahiri, "Resampling Methods for Dependent Data", 2003)
resamples whole stretches of ``block_size`` consecutive chunks, keeping the dependence inside
a window, and the lower ``1 - confidence_level`` quantile of the resampled Sects % is the
bound. A route is not stationary either: the setting must also reach the coverage on each of
up to ``STRETCHES`` consecutive stretches of the calibration part (the worst-stretch rule),
which on the synthetic worlds whose later stretches are harder kept the cheap settings that
the bound alone let through from failing on the test part. The estimators
(:class:`FixedSeqLength`, :class:`SeqLengthModulator`, :class:`QueryAdaptiveLength`) choose
with it, and the protocol's forward check reuses it.
"""

import math
import warnings
from itertools import pairwise

import numpy as np

from .._constraints import CONFIDENCE_LEVEL, FRACTION, POSITIVE_INT
from ..engine._grid_rules import cheapest_reaching

# Replicates of the bootstrap: the 10 % quantile of 2000 means moves by about 0.3 points
# between seeds on the Nordland half's calibration part.
N_BOOTSTRAP = 2000
# A fixed seed: the same calibration data give the same choice.
BOOTSTRAP_SEED = 0
# Fewer independent windows than this and the bootstrap has nothing to resample: the bound
# is 0 and no coverage can be promised.
MIN_WINDOWS = 2
# Consecutive stretches of the calibration part that must each reach the coverage, each of
# at least MIN_WINDOWS blocks (fewer, down to one, on a short calibration part).
STRETCHES = 4
# The rule, as the report names it.
RULE = "moving-block bootstrap lower bound and the worst stretch"
# The parameters of the coverage promise, shared by the three length rules.
COVERAGE_CONSTRAINTS = {
    "coverage": [FRACTION, None],
    "confidence_level": [CONFIDENCE_LEVEL, None],
    "block_size": [POSITIVE_INT],
}


def coverage_bound(
    met, *, block_size, confidence_level, n_bootstrap=N_BOOTSTRAP, seed=BOOTSTRAP_SEED
):
    """Lower confidence bound, in percent, of the share of chunks meeting the target.

    Each of ``n_bootstrap`` replicates draws ``k = ceil(n_chunks / block_size)`` block starts
    uniformly from ``0 .. n_chunks - block_size`` (``numpy.random.default_rng(seed).integers``,
    shape ``(n_bootstrap, k)``), strings the blocks ``met[start : start + block_size]``
    together, keeps the first ``n_chunks`` values and takes their mean. The bound is
    ``100 * numpy.quantile(means, 1 - confidence_level)``. Every setting (row of ``met``) is
    resampled with the same blocks, so the bounds of two settings compare like for like.

    Parameters
    ----------
    met : array-like of bool, shape (n_settings, n_chunks) or (n_chunks,)
        Whether each chunk, in route order, meets the target under each candidate setting.
    block_size : int
        Consecutive chunks per block: those that share frames with one window,
        ``chunk_gap(chunks) + 1`` (15 for windows of 75 frames every 5), or 1 for chunks
        that do not overlap.
    confidence_level : float or None
        In (0, 1); None gives the point estimate, the Sects % itself (no promise).
    n_bootstrap : int, default=2000
    seed : int, default=0

    Returns
    -------
    bound : ndarray of float64, shape (n_settings,), or float for 1-D ``met``
        0 where the chunks hold fewer than ``MIN_WINDOWS`` = 2 blocks.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq.model._coverage import coverage_bound
    >>> windows = np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1, 1, 0], dtype=bool)
    >>> met = np.repeat(windows, 15)  # 180 chunks, 15 per window: 12 independent windows
    >>> coverage_bound(met, block_size=1, confidence_level=None)
    75.0
    >>> round(coverage_bound(met, block_size=1, confidence_level=0.9), 1)  # as if 180
    71.1
    >>> round(coverage_bound(met, block_size=15, confidence_level=0.9), 1)
    65.0
    """
    met = np.asarray(met, dtype=bool)
    single = met.ndim == 1
    met = np.atleast_2d(met)
    n_chunks = met.shape[1]
    if confidence_level is None:
        bound = 100.0 * met.mean(axis=1)
    elif n_chunks < MIN_WINDOWS * block_size:
        bound = np.zeros(met.shape[0])
    else:
        bound = 100.0 * np.quantile(
            _resampled_means(met, block_size, n_bootstrap, seed), 1.0 - confidence_level, axis=1
        )
    return float(bound[0]) if single else bound


def _resampled_means(met, block_size, n_bootstrap, seed):
    """The mean of ``met`` over each replicate of the moving-block bootstrap: (n_settings,
    n_bootstrap), from cumulative sums instead of copying the blocks."""
    n_chunks = met.shape[1]
    n_blocks = math.ceil(n_chunks / block_size)
    starts = np.random.default_rng(seed).integers(
        0, n_chunks - block_size + 1, size=(n_bootstrap, n_blocks)
    )
    running = np.concatenate([np.zeros((len(met), 1), np.int64), np.cumsum(met, axis=1)], axis=1)
    first = np.arange(n_chunks - block_size + 1)
    whole = running[:, first + block_size] - running[:, first]
    # The last block is cut where the replicate reaches n_chunks.
    last = n_chunks - (n_blocks - 1) * block_size
    cut = running[:, first + last] - running[:, first]
    total = cut[:, starts[:, -1]]
    for column in range(n_blocks - 1):
        total += whole[:, starts[:, column]]
    return total / n_chunks


def stretch_edges(n_chunks, block_size, n_stretches=STRETCHES):
    """Edges of up to ``n_stretches`` consecutive stretches of ``n_chunks`` chunks, each of
    at least ``MIN_WINDOWS`` blocks where there are enough chunks; at least one stretch.

    Examples
    --------
    >>> from skvprseq.model._coverage import stretch_edges
    >>> stretch_edges(171, 15).tolist()  # the Nordland half's calibration part
    [0, 43, 86, 128, 171]
    >>> stretch_edges(50, 15).tolist()
    [0, 50]
    """
    count = max(1, min(n_stretches, n_chunks // (MIN_WINDOWS * block_size)))
    return np.linspace(0, n_chunks, count + 1).round().astype(int)


def stretch_count(n_stretches):
    """``n_stretches`` in words, for the report and the warnings: "1 stretch", "4 stretches"."""
    return f"{n_stretches} stretch" + ("" if n_stretches == 1 else "es")


def worst_stretch(met, block_size):
    """Sects % of the worst of the stretches of :func:`stretch_edges`, per setting (row)."""
    edges = stretch_edges(met.shape[1], block_size)
    return 100.0 * np.min([met[:, start:stop].mean(axis=1) for start, stop in pairwise(edges)], 0)


def choose_setting(met, chunk_cost, coverage, *, block_size, confidence_level):
    """The cheapest setting whose lower bound and worst stretch reach ``100 * coverage``.

    Parameters
    ----------
    met : ndarray of bool, shape (n_settings, n_chunks)
        Whether each chunk, in route order, meets the target under each candidate setting.
    chunk_cost : ndarray of float, shape (n_settings, n_chunks)
        The mean sequence length each chunk uses under each setting; a setting costs its
        mean over the chunks.
    coverage : float
    block_size : int
    confidence_level : float or None
        None compares the Sects % itself with the coverage, without the stretches (the rule
        before the bound).

    Returns
    -------
    best : int
        The cheapest setting whose bound and worst stretch both reach the coverage (ties:
        the higher criterion); where none does, the safest: the highest criterion, then
        (where they tie, as at 0 on a short calibration part) the highest Sects %, then the
        cheapest.
    supported : bool
        Whether some setting reaches the coverage.
    criterion : ndarray of float64, shape (n_settings,)
        What is compared with ``100 * coverage`` (:func:`criterion_of`).
    """
    criterion = criterion_of(met, block_size, confidence_level)[0]
    return (*choose_by_bound(criterion, met, chunk_cost, coverage), criterion)


def criterion_of(met, block_size, confidence_level):
    """``(criterion, bound, worst)`` per setting: the lower bound (:func:`coverage_bound`),
    the Sects % of the worst stretch (:func:`worst_stretch`) and the smaller of the two, which
    is compared with the coverage (the Sects % itself without a level)."""
    bound = coverage_bound(met, block_size=block_size, confidence_level=confidence_level)
    worst = worst_stretch(met, block_size)
    return (bound if confidence_level is None else np.minimum(bound, worst)), bound, worst


def choose_by_bound(bound, met, chunk_cost, coverage):
    """``(best, supported)`` of :func:`choose_setting` for a given criterion per setting."""
    cost = chunk_cost.mean(axis=1)
    best, supported = cheapest_reaching(bound, cost, coverage)
    if not supported:
        best = int(np.lexsort((cost, -met.mean(axis=1), -bound))[0])
    return best, supported


def calibration_record(settings, met, chunk_cost, coverage, *, block_size, confidence_level):
    """Choose the setting and return ``(best, record)``: what the choice saw, for the
    fitted estimators' ``coverage_`` and the protocol's forward check.

    The record holds the candidate ``settings``, their ``sects`` (point estimates),
    ``bound``, ``worst_stretch`` (of ``n_stretches``), ``criterion`` (the smaller of the
    two, what is compared with the coverage) and ``mean_length``, the per-chunk tables
    ``met`` and ``chunk_length``, the ``confidence_level``, ``block_size``, ``n_windows``
    (chunks / block size: about as many independent windows), the index of the ``chosen``
    setting, ``supported`` (the criterion of some setting reaches the coverage) and
    ``reached`` (the chosen setting's point estimate reaches it).
    """
    criterion, bound, worst = criterion_of(met, block_size, confidence_level)
    best, supported = choose_by_bound(criterion, met, chunk_cost, coverage)
    sects = 100.0 * met.mean(axis=1)
    return best, {
        "settings": np.asarray(settings),
        "sects": sects,
        "bound": bound,
        "worst_stretch": worst,
        "criterion": criterion,
        "n_stretches": len(stretch_edges(met.shape[1], block_size)) - 1,
        "mean_length": chunk_cost.mean(axis=1),
        "met": met,
        "chunk_length": chunk_cost,
        "confidence_level": confidence_level,
        "block_size": int(block_size),
        "n_windows": met.shape[1] / block_size,
        "chosen": int(best),
        "supported": bool(supported),
        "reached": bool(sects[best] >= 100.0 * coverage - 1e-9),
    }


def calibrate(estimator, settings, met, chunk_cost, what, stacklevel):
    """Choose among ``settings`` with the ``coverage``, ``confidence_level`` and
    ``block_size`` of ``estimator``, warning where the coverage cannot be supported:
    ``(index of the chosen setting, record)`` (see :func:`calibration_record`)."""
    coverage, level = estimator.coverage, estimator.confidence_level
    best, record = calibration_record(
        settings, met, chunk_cost, coverage, block_size=estimator.block_size, confidence_level=level
    )
    if not record["supported"]:
        at = "" if level is None else f" at confidence {level:g}"
        warnings.warn(
            f"coverage={coverage:g} cannot be promised{at}: on {met.shape[1]} calibration "
            f"chunks (about {record['n_windows']:.1f} independent windows, "
            f"{stretch_count(record['n_stretches'])}) no {what} has a lower bound and a worst "
            f"stretch of at least {100 * coverage:g} % (best: {record['criterion'].max():.1f} %); "
            f"keeping the safest {what}",
            UserWarning,
            stacklevel=stacklevel + 1,
        )
    return best, record
