"""The definitions of the user guide's Definitions page (docs/user_guide/definitions.rst) as
plain loops, one chunk, query or feature at a time, each citing its rule by its label there
(``def-...``). They never call skvprseq: a test compares the package against them, not against
itself. Tests reach them through the ``oracle`` fixture, or import this module.
"""

import math

import numpy as np

# Matching (Definitions: def-frame-similarity to def-recall, def-per-query).


def cosine(query, reference):
    query = query.astype(np.float64)
    reference = reference.astype(np.float64)
    dots = query @ reference.T
    return dots / np.outer(np.linalg.norm(query, axis=1), np.linalg.norm(reference, axis=1))


def euclidean(query, reference):
    query = query.astype(np.float64)
    reference = reference.astype(np.float64)
    return -np.sqrt(((query[:, None, :] - reference[None, :, :]) ** 2).sum(axis=-1))


def offsets_of(length, alignment):
    """The offsets k of a sequence of ``length`` frames (Definitions: def-offsets)."""
    if alignment == "centered":
        return range(-(length // 2), length - length // 2)
    return range(-(length - 1), 1)


def sequence_score(similarity, i, j, length, alignment):
    """Mean of the frame similarities along the sequence, terms outside the traverses dropped
    (Definitions: def-sequence-score)."""
    n_query, n_reference = similarity.shape
    terms = [
        similarity[i + k, j + k]
        for k in offsets_of(length, alignment)
        if 0 <= i + k < n_query and 0 <= j + k < n_reference
    ]
    return sum(terms) / len(terms)


def per_query(similarity, ground_truth, chunks, lengths, alignment="centered", exclusion=2):
    """Per-query outcomes straight from the definitions (def-match, def-per-query): for every
    chunk, query and length, whether the best candidate is correct, and its hypothesis
    strength (best score minus the best score farther than ``exclusion`` from it)."""
    correct_matrix = ground_truth.toarray()
    shape = (len(chunks), chunks.query_size, len(lengths))
    correct, confidence = np.zeros(shape, dtype=bool), np.zeros(shape)
    for column, length in enumerate(lengths):
        for c in range(len(chunks)):
            s, r = chunks.query_start[c], chunks.reference_start[c]
            for a, i in enumerate(range(s, s + chunks.query_size)):
                candidates = range(r, r + chunks.reference_size)
                scores = [sequence_score(similarity, i, j, length, alignment) for j in candidates]
                best = 0
                for t, score in enumerate(scores):
                    if score > scores[best]:  # strict: ties keep the smallest j
                        best = t
                far = [score for t, score in enumerate(scores) if abs(t - best) > exclusion]
                correct[c, a, column] = correct_matrix[i, r + best]
                confidence[c, a, column] = scores[best] - max(far) if far else np.inf
    return correct, confidence


def trajectory_score(similarity, i, j, length, alignment, slope=1.0):
    """Mean of ``S[i + k, j + floor(slope * k + 0.5)]`` over the offsets ``k`` of the sequence
    whose two frames lie inside their traverses (the slope is ``ref_scale`` times a velocity)."""
    n_query, n_reference = similarity.shape
    terms = []
    for k in offsets_of(length, alignment):
        r = j + math.floor(slope * k + 0.5)
        if 0 <= i + k < n_query and 0 <= r < n_reference:
            terms.append(similarity[i + k, r])
    return sum(terms) / len(terms)


def route_per_query(
    similarity, ground_truth, chunks, lengths, alignment="centered", velocities=(1.0,), exclusion=2
):
    """Per-query outcomes with a velocity search: each candidate scores the best of its
    trajectories at the slopes ``chunks.ref_scale * v``; the best candidate wins (ties to the
    smallest), and its strength is its score minus the best score farther than ``exclusion``."""
    return _per_query_at_slopes(
        similarity,
        ground_truth,
        chunks,
        lengths,
        alignment,
        lambda length: [chunks.ref_scale * v for v in velocities],
        exclusion,
    )


def _per_query_at_slopes(
    similarity, ground_truth, chunks, lengths, alignment, slopes_of, exclusion
):
    """The loop of ``route_per_query``, with the slopes of each length from ``slopes_of``."""
    correct_matrix = ground_truth.toarray()
    shape = (len(chunks), chunks.query_size, len(lengths))
    correct, confidence = np.zeros(shape, dtype=bool), np.zeros(shape)
    for column, length in enumerate(lengths):
        slopes = slopes_of(length)
        for c in range(len(chunks)):
            s, r = chunks.query_start[c], chunks.reference_start[c]
            for a, i in enumerate(range(s, s + chunks.query_size)):
                scores = [
                    max(trajectory_score(similarity, i, j, length, alignment, v) for v in slopes)
                    for j in range(r, r + chunks.reference_size)
                ]
                best = 0
                for t, score in enumerate(scores):
                    if score > scores[best]:
                        best = t
                far = [score for t, score in enumerate(scores) if abs(t - best) > exclusion]
                correct[c, a, column] = correct_matrix[i, r + best]
                confidence[c, a, column] = scores[best] - max(far) if far else np.inf
    return correct, confidence


def speed_range_velocities(length, lo, hi):
    """The velocities of a speed range at ``length`` (Definitions: def-speed-range): ``e / (L -
    1)`` for every integer ``e`` from ``lo (L - 1)`` to ``hi (L - 1)`` (products rounded to 9
    decimals), ``[1.0]`` at ``L = 1``."""
    if length == 1:
        return [1.0]
    span = length - 1
    return [
        e / span for e in range(math.ceil(round(lo * span, 9)), math.floor(round(hi * span, 9)) + 1)
    ]


def speed_range_per_query(
    similarity,
    ground_truth,
    chunks,
    lengths,
    alignment="centered",
    speed_range=(0.6, 1.6),
    exclusion=2,
):
    """Per-query outcomes with a speed range: at each length, each candidate scores the best
    of its trajectories over that length's velocities; otherwise as ``route_per_query``."""
    return _per_query_at_slopes(
        similarity,
        ground_truth,
        chunks,
        lengths,
        alignment,
        lambda length: [chunks.ref_scale * v for v in speed_range_velocities(length, *speed_range)],
        exclusion,
    )


def ranks(similarity, ground_truth, chunks, lengths, alignment="centered"):
    """Per query and length: 1 + the number of the window's candidates scoring strictly
    higher than the query's best correct candidate, 0 where the window holds none."""
    correct_matrix = ground_truth.toarray()
    rank = np.zeros((len(chunks), chunks.query_size, len(lengths)), dtype=np.int64)
    for column, length in enumerate(lengths):
        for c in range(len(chunks)):
            s, r = chunks.query_start[c], chunks.reference_start[c]
            for a, i in enumerate(range(s, s + chunks.query_size)):
                candidates = range(r, r + chunks.reference_size)
                scores = [sequence_score(similarity, i, j, length, alignment) for j in candidates]
                good = [x for x, j in zip(scores, candidates) if correct_matrix[i, j]]
                if good:
                    rank[c, a, column] = 1 + sum(x > max(good) for x in scores)
    return rank


def contrast_enhanced(similarity, radius):
    """Each ``S[i, j]`` minus the mean of ``S[i, j']`` over ``|j' - j| <= radius`` inside the
    reference traverse, over their population standard deviation (0 where that is 0)."""
    n_query, n_reference = similarity.shape
    enhanced = np.zeros((n_query, n_reference))
    for i in range(n_query):
        for j in range(n_reference):
            window = [
                float(similarity[i, k])
                for k in range(max(0, j - radius), min(n_reference, j + radius + 1))
            ]
            mean = sum(window) / len(window)
            spread = math.sqrt(sum((x - mean) ** 2 for x in window) / len(window))
            enhanced[i, j] = (similarity[i, j] - mean) / spread if spread > 0 else 0.0
    return enhanced


def sweep(similarity, ground_truth, chunks, lengths, alignment="centered"):
    """Recall@1 straight from the definition: the share of each chunk's queries matched
    correctly."""
    correct, _ = per_query(similarity, ground_truth, chunks, lengths, alignment)
    return correct.mean(axis=1)


def adaptive_lengths(confidence, threshold, lengths, evidence="mean", frames=None):
    """Per query, the shortest length whose confidence (times the frames the sequence holds,
    by default its length, for summed evidence) reaches the threshold, else the longest."""
    chosen = np.empty(confidence.shape[:2], dtype=np.int64)
    for c, chunk in enumerate(confidence):
        for q, values in enumerate(chunk):
            held = lengths if frames is None else frames[c, q]
            reaching = [
                length
                for length, value, n in zip(lengths, values, held)
                if float(value) * (n if evidence == "sum" else 1) >= threshold
            ]
            chosen[c, q] = reaching[0] if reaching else lengths[-1]
    return chosen


def per_query_recall(correct, chosen, lengths):
    """Each chunk's recall when each query uses its own length."""
    lengths = list(lengths)
    return [
        sum(row[lengths.index(length)] for row, length in zip(chunk, chunk_lengths)) / len(chunk)
        for chunk, chunk_lengths in zip(correct, chosen)
    ]


# Ground truth (Definitions: def-ground-truth).


def dense_ground_truth(pairs, n_query, n_reference):
    """The boolean matrix with True at each (query, reference) pair."""
    dense = np.zeros((n_query, n_reference), dtype=bool)
    for query, reference in pairs:
        dense[query, reference] = True
    return dense


def tolerance_band(n_query, n_reference, tolerance):
    """Query i matches reference j when |i - j| <= tolerance."""
    return np.array([[abs(i - j) <= tolerance for j in range(n_reference)] for i in range(n_query)])


def within_radius(query_xy, reference_xy, radius):
    """Query i matches reference j when their positions are at most ``radius`` apart."""
    return np.array([[math.dist(q, r) <= radius for r in reference_xy] for q in query_xy])


# The rules of the length grid (Definitions: def-required-length to def-fixed-baselines).


def required_lengths(recall, lengths, target):
    """The paper's label rule, one chunk at a time: the shortest length meeting the target,
    else the shortest of the lengths with the best recall."""
    required = []
    for row in recall:
        meeting = [length for length, value in zip(lengths, row) if value >= target]
        if meeting:
            required.append(min(meeting))
        else:
            best = max(row)
            required.append(min(length for length, value in zip(lengths, row) if value == best))
    return np.array(required, dtype=np.int64)


def snap(raw, lengths):
    """The grid length nearest to each raw length, ties to the longer one."""
    snapped = []
    for value in raw:
        distances = [abs(value - length) for length in lengths]
        nearest = min(distances)
        snapped.append(max(length for length, d in zip(lengths, distances) if d == nearest))
    return np.array(snapped, dtype=np.int64)


def recall_at(Y, predicted, lengths):
    """Each chunk's recall at its own predicted length."""
    lengths = list(lengths)
    return [row[lengths.index(length)] for row, length in zip(Y, predicted)]


def sects(Y, predicted, lengths, target):
    """Sects %: the percentage of chunks whose recall at their length meets the target."""
    hits = sum(value >= target for value in recall_at(Y, predicted, lengths))
    return 100.0 * hits / len(Y)


def operating_curve(Y, lengths, target):
    """Sects % of every fixed length."""
    return [sects(Y, [length] * len(Y), lengths, target) for length in lengths]


def curve_at(curve, lengths, length):
    """The curve linearly interpolated between its two grid neighbours; flat beyond the grid."""
    lengths = list(lengths)
    if length <= lengths[0]:
        return curve[0]
    if length >= lengths[-1]:
        return curve[-1]
    for left, right, low, high in zip(lengths, lengths[1:], curve, curve[1:]):
        if left <= length <= right:
            return low + (high - low) * (length - left) / (right - left)


def envelope(curve):
    """The running maximum of a curve: at each grid length, the best value at it or before."""
    best, out = -float("inf"), []
    for value in curve:
        best = max(best, value)
        out.append(best)
    return out


def envelope_at(curve, lengths, length):
    """The envelope of a curve interpolated at ``length``: the best fixed length no longer."""
    return curve_at(envelope(curve), lengths, length)


def median(values):
    """The middle value, or the mean of the two middle ones."""
    ordered = sorted(values)
    middle = len(ordered) // 2
    return ordered[middle] if len(ordered) % 2 else (ordered[middle - 1] + ordered[middle]) / 2


def margin(Y, predicted, lengths, target):
    """Sects % minus the envelope of the operating curve at the median predicted length."""
    curve = operating_curve(Y, lengths, target)
    return sects(Y, predicted, lengths, target) - envelope_at(curve, lengths, median(predicted))


def fixed_train_length(Y, lengths, target):
    """Fixed (Train Len): the shortest length whose mean recall meets the target, else the
    length with the best mean recall."""
    # Column means summed as the estimator sums them: a mean exactly at the target must not
    # depend on the summation order.
    means = list(np.asarray(Y).mean(axis=0))
    meeting = [length for length, mean in zip(lengths, means) if mean >= target]
    return min(meeting) if meeting else lengths[int(np.argmax(means))]


# Online matching (Definitions: def-online).


def trailing_match(similarity, t, window, length, exclusion=2):
    """Query ``t``'s match in ``window`` with a trailing sequence: (reference, confidence, score).

    Candidate ``j`` scores the mean of ``S[t - k, j - k]`` over ``k = 0 .. length - 1`` with
    both indices inside the traverses; the best candidate wins, ties to the smallest ``j``; its
    confidence is its score minus the best score farther than ``exclusion`` from it.
    """
    start, stop = window
    scores = []
    for j in range(start, stop):
        terms = [similarity[t - k, j - k] for k in range(length) if t - k >= 0 and j - k >= 0]
        scores.append(sum(terms) / len(terms))
    best = 0
    for u, score in enumerate(scores):
        if score > scores[best]:  # strict: ties keep the smallest
            best = u
    rivals = [score for u, score in enumerate(scores) if abs(u - best) > exclusion]
    confidence = scores[best] - max(rivals) if rivals else math.inf
    return start + best, confidence, scores[best]


def oracle_run(similarity, windows, lengths, exclusion=2):
    """``trailing_match`` for every query, with its own window and length."""
    matches = [
        trailing_match(similarity, t, tuple(windows[t]), int(lengths[t]), exclusion)
        for t in range(len(windows))
    ]
    reference, confidence, score = (np.array(column) for column in zip(*matches))
    return reference, confidence, score


def enough_for_a_promise(n_chunks, block_size):
    """Whether a calibration part of ``n_chunks`` chunks may promise a coverage: at least 8
    independent windows (chunks / block size) in 4 stretches of at least 2 blocks each."""
    n_stretches = max(1, min(4, n_chunks // (2 * block_size)))
    return n_chunks / block_size >= 8 and n_stretches >= 4


def coverage_criterion(bound, worst, n_stretches, level):
    """What a setting's coverage is judged by: the lower bound, and the worst stretch too
    where there is a level and more than one stretch (one stretch is no check)."""
    if level is None or n_stretches == 1:
        return list(bound)
    return [min(b, w) for b, w in zip(bound, worst)]


# The localizer's own prior (Definitions: def-tracking-prior).

TRACK_HISTORY, TRACK_PATIENCE, LOCK_MATCHES, LOCK_TOLERANCE = 15, 20, 10, 2


def _median(values):
    ordered = sorted(values)
    middle = len(ordered) // 2
    if len(ordered) % 2:
        return ordered[middle]
    return (ordered[middle - 1] + ordered[middle]) / 2


def track_line(times, matches, slope=None):
    """Theil and Sen's line ``(b, s)`` through the matches ``(t_i, r_i)`` (``b`` at the given
    ``slope``, when there is one)."""
    if slope is None:
        slopes = []
        for i in range(len(times)):
            for j in range(i + 1, len(times)):
                slopes.append((matches[j] - matches[i]) / (times[j] - times[i]))
        slope = _median(slopes)
    return _median([r - slope * t for t, r in zip(times, matches)]), slope


def tracked_run(similarity, length, track_window, min_slope, max_slope, exclusion=2):
    """Every query's match with ``prior="track"``, its window and whether it was tracked, one
    frame at a time, by ``trailing_match``: lists ``(reference, (start, stop), tracked)``."""
    n_reference = similarity.shape[1]
    tolerance = max(2, track_window // 8)
    times, matches = [], []
    tracking, off = False, 0
    out = []
    for t in range(similarity.shape[0]):
        if tracking:
            intercept, slope = track_line(times, matches)
            if not min_slope <= slope <= max_slope:
                slope = min(max(slope, min_slope), max_slope)
                intercept, _ = track_line(times, matches, slope)
            predicted = math.floor(intercept + slope * t + 0.5)
            start = min(max(predicted - track_window // 2, 0), n_reference - track_window)
            window = (start, start + track_window)
        else:
            window = (0, n_reference)
        match, _, _ = trailing_match(similarity, t, window, length, exclusion)
        out.append((match, window, tracking))
        if tracking:
            if abs(match - predicted) > tolerance:
                off += 1
                if off >= TRACK_PATIENCE:
                    tracking, times, matches = False, [], []
                continue
            off = 0
        times, matches = [*times, t][-TRACK_HISTORY:], [*matches, match][-TRACK_HISTORY:]
        if not tracking and len(matches) >= LOCK_MATCHES:
            last_times, last = times[-LOCK_MATCHES:], matches[-LOCK_MATCHES:]
            intercept, slope = track_line(last_times, last)
            if min_slope <= slope <= max_slope and all(
                abs(r - (intercept + slope * s)) <= LOCK_TOLERANCE for s, r in zip(last_times, last)
            ):
                tracking, off = True, 0
    return out


# The candidate search (Definitions: def-candidate-vote).


def top_matches(similarity, i, window, k):
    """The ``k`` best single-frame matches of query frame ``i`` inside ``window`` (start,
    stop), best first, ties to the smallest reference frame."""
    start, stop = window
    order = sorted(range(start, stop), key=lambda j: (-similarity[i, j], j))
    return order[:k]


def candidate_vote(similarity, i, window, length, alignment, k, slopes=(1.0,)):
    """The candidates of query ``i`` at ``length``: for every frame ``i + k`` of its sequence
    inside the query traverse, each of its top matches ``m`` votes for ``m - floor(s * k +
    0.5)`` at each slope ``s``; the votes inside the window."""
    n_query = similarity.shape[0]
    start, stop = window
    votes = set()
    for offset in offsets_of(length, alignment):
        if not 0 <= i + offset < n_query:
            continue
        for m in top_matches(similarity, i + offset, window, k):
            for slope in slopes:
                j = m - math.floor(slope * offset + 0.5)
                if start <= j < stop:
                    votes.add(j)
    return sorted(votes)


def candidate_per_query(
    similarity,
    ground_truth,
    chunks,
    lengths,
    k,
    alignment="centered",
    velocities=(1.0,),
    exclusion=2,
):
    """Per-query outcomes of the candidate search: the best of the voted candidates (ties to
    the smallest), correct or not, its score minus the best score among the candidates
    farther than ``exclusion`` from it, and the rank of the best correct candidate among
    them (0 where none is correct)."""
    correct_matrix = ground_truth.toarray()
    shape = (len(chunks), chunks.query_size, len(lengths))
    correct = np.zeros(shape, dtype=bool)
    confidence, rank = np.zeros(shape), np.zeros(shape, dtype=np.int64)
    slopes = [chunks.ref_scale * v for v in velocities]
    for column, length in enumerate(lengths):
        for c in range(len(chunks)):
            s, r = chunks.query_start[c], chunks.reference_start[c]
            window = (r, r + chunks.reference_size)
            for a, i in enumerate(range(s, s + chunks.query_size)):
                candidates = candidate_vote(similarity, i, window, length, alignment, k, slopes)
                scores = [
                    max(trajectory_score(similarity, i, j, length, alignment, v) for v in slopes)
                    for j in candidates
                ]
                best = 0
                for t, value in enumerate(scores):
                    if value > scores[best]:
                        best = t
                chosen = candidates[best]
                far = [x for x, j in zip(scores, candidates) if abs(j - chosen) > exclusion]
                good = [x for x, j in zip(scores, candidates) if correct_matrix[i, j]]
                correct[c, a, column] = correct_matrix[i, chosen]
                confidence[c, a, column] = scores[best] - max(far) if far else np.inf
                rank[c, a, column] = 1 + sum(x > max(good) for x in scores) if good else 0
    return correct, confidence, rank
