"""The prior a robot has without GPS: its own track (or none, a global search). Decides, before
each step, the window of reference frames the localizer searches, from the matches it made.

The rule (Definitions: def-tracking-prior). A track is Theil and Sen's robust line ``r = b +
s t`` through matches ``(t_i, r_i)`` (query frame, matched reference frame): ``s`` the median
of the pairwise slopes ``(r_j - r_i) / (t_j - t_i)``, ``b`` the median of ``r_i - s t_i`` (a
few wrong matches do not move it). The localizer keeps its last ``TRACK_HISTORY`` matches
that it did not reject. With the slopes ``[min_slope, max_slope]`` of a moving robot:

- searching globally, every match is kept; the localizer locks on when the track of its last
  ``LOCK_MATCHES`` kept matches has a slope in the range and they all lie within
  ``LOCK_TOLERANCE`` frames of it;
- tracking, frame ``t`` searches the ``track_window`` frames centered on ``floor(b + s t +
  0.5)`` of the kept matches' track (when ``s`` is outside the range: clipped into it, and
  ``b`` the median of ``r_i - s t_i`` at the clipped ``s``), shifted inside the reference; its
  match is
  kept when it lies within ``track_tolerance(track_window)`` frames of that prediction, and
  is otherwise off track, and not kept (the track goes on by dead reckoning);
- after ``PATIENCE`` consecutive off-track steps the localizer is lost: the kept matches are
  forgotten and the next step searches globally.
"""

import math

import numpy as np

__all__ = [
    "LOCK_MATCHES",
    "LOCK_TOLERANCE",
    "PATIENCE",
    "TRACK_HISTORY",
    "Tracker",
    "track_tolerance",
]

# Matches the track is fitted to: enough for a median to ignore a few wrong ones, few enough
# to follow a change of speed within a second or two of frames.
TRACK_HISTORY = 15
# Consecutive off-track steps before the track is given up: wrong matches come in runs even
# inside the right window (a stretch where the seasons differ most), which the track rides
# out by dead reckoning.
PATIENCE = 20
# How far from their track the K matches of a global search may lie for the localizer to lock
# on: the usual ground-truth tolerance. Right matches follow a line that closely; the matches
# of a hub (a frame resembling many queries) scatter.
LOCK_TOLERANCE = 2
# The kept matches a lock looks at: fewer than the track keeps, so that the localizer finds
# itself within a few frames of a run of right global matches.
LOCK_MATCHES = 10


def _intercept(times, matches, slope):
    times, matches = np.asarray(times, dtype=np.float64), np.asarray(matches, dtype=np.float64)
    return float(np.median(matches - slope * times))


def _line(times, matches):
    """Theil and Sen's line ``(b, s)`` through the matches ``(t_i, r_i)``."""
    times, matches = np.asarray(times, dtype=np.float64), np.asarray(matches, dtype=np.float64)
    first, second = np.triu_indices(len(times), k=1)
    slope = float(np.median((matches[second] - matches[first]) / (times[second] - times[first])))
    return _intercept(times, matches, slope), slope


def track_tolerance(track_window):
    """How far a match may lie from its track and be on it: an eighth of the window, at least
    2 frames (the usual ground-truth tolerance). (On Nordland at a speed wandering at random,
    a twelfth gave Recall@1 0.634 where an eighth gives 0.587, and the same on the swinging
    speed; but the test part's Recall@1 that evaluate simulates then agreed less closely with
    a cold start there, 2.3 points against 1.6 on the tests' synthetic pair.)"""
    return max(2, track_window // 8)


class Tracker:
    """The windows of ``prior="track"`` or ``"global"`` for one traverse (see the module).

    Parameters
    ----------
    n_reference : int
        Frames in the reference traverse.
    prior : {"track", "global"}
    track_window : int
        Frames in a tracked window, ``1 <= track_window <= n_reference``.
    min_slope, max_slope : float
        The slopes of a moving track, in reference frames per query frame.
    """

    def __init__(self, n_reference, prior, track_window, min_slope, max_slope):
        self.n_reference, self.prior, self.size = n_reference, prior, track_window
        self.min_slope, self.max_slope = min_slope, max_slope
        self.tolerance = track_tolerance(track_window)
        self.reset()

    def reset(self):
        self.t = 0  # the query frame of the next step
        self.tracking = False
        self.times, self.matches = [], []  # the last K matches kept
        self.off = 0  # consecutive tracked steps off track
        self.predicted = None  # the tracked step's predicted reference frame

    def line(self, clip=False):
        """``(b, s)`` of the kept matches' track; with ``clip``, ``s`` clipped to the moving
        slopes and ``b`` the median of ``r_i - s t_i`` at the clipped slope."""
        intercept, slope = _line(self.times, self.matches)
        if clip and not self.min_slope <= slope <= self.max_slope:
            slope = min(max(slope, self.min_slope), self.max_slope)
            intercept = _intercept(self.times, self.matches, slope)
        return intercept, slope

    def window(self):
        """``(start, stop, tracked)`` of the next step."""
        if not self.tracking:
            self.predicted = None
            return 0, self.n_reference, False
        intercept, slope = self.line(clip=True)
        self.predicted = math.floor(intercept + slope * self.t + 0.5)
        start = min(max(self.predicted - self.size // 2, 0), self.n_reference - self.size)
        return start, start + self.size, True

    def update(self, match):
        """Record the match of the step whose window :meth:`window` gave."""
        t, self.t = self.t, self.t + 1
        if self.prior == "global":
            return
        if self.tracking:
            if abs(int(match) - self.predicted) > self.tolerance:
                self.off += 1
                if self.off >= PATIENCE:
                    self.lose()
                return
            self.off = 0
        self.times.append(t)
        self.matches.append(int(match))
        del self.times[:-TRACK_HISTORY], self.matches[:-TRACK_HISTORY]
        if not self.tracking and len(self.matches) >= LOCK_MATCHES:
            times, matches = self.times[-LOCK_MATCHES:], self.matches[-LOCK_MATCHES:]
            intercept, slope = _line(times, matches)
            residuals = np.abs(np.asarray(matches) - (intercept + slope * np.array(times)))
            if self.min_slope <= slope <= self.max_slope and (residuals <= LOCK_TOLERANCE).all():
                self.tracking, self.off = True, 0

    def lose(self):
        """Give the track up: the next step searches globally, from no kept matches."""
        self.tracking = False
        self.times, self.matches = [], []
