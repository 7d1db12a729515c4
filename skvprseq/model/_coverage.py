"""The coverage promise: a lower confidence bound of Sects % that respects overlapping chunks,
and the cheapest setting whose bound reaches the coverage asked.

Consecutive chunks share most of their frames (75-frame windows every 5 frames share 70), so
the calibration chunks are not independent draws: 170 of them hold about 12 disjoint windows.
A moving-block bootstrap (Kunsch 1989; Lahiri, "Resampling Methods for Dependent Data", 2003)
resamples whole stretches of ``block_size`` consecutive chunks, keeping the dependence inside
a window, and the lower ``1 - confidence_level`` quantile of the resampled Sects % is the
bound. The estimators (:class:`FixedSeqLength`, :class:`SeqLengthModulator`,
:class:`QueryAdaptiveLength`) choose with it, and the protocol's forward check reuses it.
"""

import math
import warnings
from numbers import Integral, Real

import numpy as np

from .._compat import Interval
from ..engine._grid import _cheapest_reaching

# Replicates of the bootstrap: the 10 % quantile of 2000 means moves by about 0.3 points
# between seeds on the Nordland half's calibration part.
N_BOOTSTRAP = 2000
# A fixed seed: the same calibration data give the same choice.
BOOTSTRAP_SEED = 0
# Fewer independent windows than this and the bootstrap has nothing to resample: the bound
# is 0 and no coverage can be promised.
MIN_WINDOWS = 2
# The rule, as the report names it.
RULE = "moving-block bootstrap lower bound"
# The parameters of the coverage promise, shared by the three length rules.
COVERAGE_CONSTRAINTS = {
    "coverage": [Interval(Real, 0, 1, closed="right"), None],
    "confidence_level": [Interval(Real, 0, 1, closed="neither"), None],
    "block_size": [Interval(Integral, 1, None, closed="left")],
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


def choose_setting(met, chunk_cost, coverage, *, block_size, confidence_level):
    """The cheapest setting whose lower bound of Sects % reaches ``100 * coverage``.

    Parameters
    ----------
    met : ndarray of bool, shape (n_settings, n_chunks)
        Whether each chunk meets the target under each candidate setting.
    chunk_cost : ndarray of float, shape (n_settings, n_chunks)
        The mean sequence length each chunk uses under each setting; a setting costs its
        mean over the chunks.
    coverage : float
    block_size : int
    confidence_level : float or None

    Returns
    -------
    best : int
        The cheapest setting whose bound reaches the coverage (ties: the higher bound); where
        none does, the safest: the highest bound, then (where the bounds tie, as at 0 on a
        short calibration part) the highest Sects %, then the cheapest.
    supported : bool
        Whether the bound of some setting reaches the coverage.
    bound : ndarray of float64, shape (n_settings,)
    """
    bound = coverage_bound(met, block_size=block_size, confidence_level=confidence_level)
    return (*choose_by_bound(bound, met, chunk_cost, coverage), bound)


def choose_by_bound(bound, met, chunk_cost, coverage):
    """``(best, supported)`` of :func:`choose_setting` for given bounds."""
    cost = chunk_cost.mean(axis=1)
    best, supported = _cheapest_reaching(bound, cost, coverage)
    if not supported:
        best = int(np.lexsort((cost, -met.mean(axis=1), -bound))[0])
    return best, supported


def calibration_record(settings, met, chunk_cost, coverage, *, block_size, confidence_level):
    """Choose the setting and return ``(best, record)``: what the choice saw, for the
    fitted estimators' ``coverage_`` and the protocol's forward check.

    The record holds the candidate ``settings``, their ``sects`` (point estimates),
    ``bound`` and ``mean_length``, the per-chunk tables ``met`` and ``chunk_length``, the
    ``confidence_level``, ``block_size``, ``n_windows`` (chunks / block size: about as many
    independent windows), the index of the ``chosen`` setting, ``supported`` (the bound of
    some setting reaches the coverage) and ``reached`` (the chosen setting's point estimate
    reaches it).
    """
    best, supported, bound = choose_setting(
        met, chunk_cost, coverage, block_size=block_size, confidence_level=confidence_level
    )
    sects = 100.0 * met.mean(axis=1)
    return best, {
        "settings": np.asarray(settings),
        "sects": sects,
        "bound": bound,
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
        safest = int(np.argmax(record["bound"]))
        at = "" if level is None else f" at confidence {level:g}"
        warnings.warn(
            f"coverage={coverage:g} cannot be promised{at}: on {met.shape[1]} calibration "
            f"chunks (about {record['n_windows']:.1f} independent windows) the best lower "
            f"bound of any {what} is {record['bound'][safest]:.1f} %; keeping the safest "
            f"{what} (the highest bound)",
            UserWarning,
            stacklevel=stacklevel + 1,
        )
    return best, record
