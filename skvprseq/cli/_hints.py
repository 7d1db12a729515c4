"""Hints about the form of the user's inputs, printed where a result suggests they are wrong: a
ground truth that no length can meet, traverses of different lengths matched at one rate."""

import numpy as np
import scipy.sparse as sp

# Reference frames per query frame that differ from 1 only in the third decimal are one rate
# (a few frames more at one end), not two.
_SAME_RATE = 0.005


def _references_per_query(truth):
    counts = np.diff(sp.csr_array(truth).indptr)
    matched = counts[counts > 0]
    return float(matched.mean()) if matched.size else 0.0


def ground_truth_hint(args, sweep, truth, target_recall):
    """A line saying that no length meets ``target_recall`` on any chunk, with the tolerance
    to try, or None when some chunk meets it (or no target is given)."""
    if target_recall is None or (sweep.recall >= target_recall).any():
        return None
    best = sweep.recall.max(axis=0)
    at = int(np.argmax(best))
    per_query = _references_per_query(truth)
    said = (
        f"hint: no chunk meets the target {target_recall:g} at any length (the best chunk "
        f"reaches {best[at]:.2f}, at length {sweep.lengths[at]}); the ground truth gives "
        f"{per_query:.1f} correct reference frames per matched query"
    )
    if getattr(args, "tolerance", None) is not None:
        wider, away = max(2, 2 * args.tolerance), args.tolerance + 1
        frames = "frame" if away == 1 else "frames"
        return f"{said}: a match {away} {frames} away is wrong; try --tolerance {wider}"
    if getattr(args, "radius", None) is not None:
        return f"{said}: try a larger --radius than {args.radius:g}"
    return (
        f"{said}: a ground truth exact to the frame counts a match one or two frames away as "
        "wrong; for frame-aligned traverses try --tolerance 2 instead of --ground-truth, or "
        "widen the file's matches to a few frames either side"
    )


def rate_hint(args, n_query, n_reference, windows):
    """A line saying what --ref-scale the frame counts suggest, when they differ and linear
    windows are placed at --ref-scale 1; None otherwise."""
    if windows != "linear" or args.ref_scale != 1 or n_query == 0:
        return None
    ratio = n_reference / n_query
    if abs(ratio - 1) <= _SAME_RATE:
        return None
    return (
        f"hint: the query has {n_query} frames and the reference {n_reference}, but the "
        f"windows are placed at --ref-scale 1 (one reference frame per query frame); if the "
        f"traverses cover the same route, their counts suggest --ref-scale {ratio:.3g}"
    )
