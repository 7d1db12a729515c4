"""The localizer's own prior: what a tracked step costs, and what the track is worth on a real
route driven at a varying speed.

1. Step times, one BLAS thread, sequences of 21 frames, five velocities (0.6 .. 1.6), a
   4000-frame reference of 4096 float32 features (the size of ``bench_online.py``): the
   median step of ``prior="track"`` over its tracked steps (and over its global ones), of a
   window of 75 given each step (``aligned_windows``), and of windows from noisy positions
   (``windows_from_positions``, 3 frames of noise, radius 37: windows of varying size that
   step back as often as forward, the ``--windows positions`` path). Quietest of
   ``--repeat`` runs.
2. Recall@1 on the Nordland half driven at a varying speed: query frame ``i`` is winter frame
   ``round(t_i)``, ``t`` advancing by a speed between 0.6 and 1.6 reference frames a frame
   (a smooth swing, the real-routes benchmark's route, and a smooth random profile with a
   fixed seed); the reference is the summer traverse; ground truth within 2 frames; trailing
   sequences of 21 with the five velocities. Three priors: windows of 75 centered on the truth
   (what a calibration with ground-truth windows sees), ``prior="track"`` (switched on at the
   route's start, knowing nothing) and ``prior="global"`` (the whole reference each frame).
   For the track: the share of frames tracked, how often it lost its track, and Recall@1
   over its tracked and its global frames.

Run: ``python benchmarks/bench_tracking.py`` (``--data DIR`` for another copy of the Nordland
folders, ``--no-nordland`` for part 1 only).
"""

import argparse
import time

import numpy as np
from _pairs import NORDLAND, nordland_pair, random_walk_pair
from _routes import _truth, speed_profile
from threadpoolctl import threadpool_limits

import skvprseq as sv

VELOCITIES = (0.6, 0.8, 1.0, 1.25, 1.6)
LENGTH = 21
WINDOW = 75


def step_times(localizer, query, windows=None, frames=1000, warmup=25):
    """Per-step times in ms after ``warmup`` steps, and whether each step was tracked."""
    times, tracked = np.empty(frames), np.zeros(frames, dtype=bool)
    for t in range(warmup + frames):
        window = None if windows is None else windows[t]
        began = time.perf_counter()
        match = localizer.step(query[t], window) if window is not None else localizer.step(query[t])
        elapsed = time.perf_counter() - began
        if t >= warmup:
            times[t - warmup], tracked[t - warmup] = 1e3 * elapsed, match.tracked
    return times, tracked


def latency(repeat, frames):
    n_frames, n_features = 4000, 4096
    query, reference = random_walk_pair(n_frames, n_features)
    rng = np.random.default_rng(0)
    reference_xy = np.c_[np.arange(n_frames, dtype=np.float64), np.zeros(n_frames)]
    query_xy = reference_xy + np.c_[rng.normal(scale=3.0, size=n_frames), np.zeros(n_frames)]
    position_windows = sv.windows_from_positions(query_xy, reference_xy, radius=WINDOW // 2)
    sizes = position_windows[:, 1] - position_windows[:, 0]
    back = np.mean(np.diff(position_windows[:, 0]) < 0)
    print(
        f"Step times: reference of {n_frames} frames x {n_features} float32 features, length "
        f"{LENGTH}, velocities {list(VELOCITIES)}, one BLAS thread, quietest of {repeat} runs "
        f"of {frames} frames"
    )
    options = {"length": LENGTH, "velocities": VELOCITIES}
    runs = {
        "prior='track'": (lambda: sv.OnlineLocalizer(reference, prior="track", **options), None),
        f"window of {WINDOW} each step (aligned_windows)": (
            lambda: sv.OnlineLocalizer(reference, **options),
            sv.aligned_windows(n_frames, size=WINDOW),
        ),
        f"windows from positions ({sizes.min()}-{sizes.max()} frames, {back:.0%} step back)": (
            lambda: sv.OnlineLocalizer(reference, **options),
            position_windows,
        ),
    }
    with threadpool_limits(1):
        for name, (make, windows) in runs.items():
            results = [step_times(make(), query, windows, frames) for _ in range(repeat)]
            times, tracked = min(results, key=lambda run: np.median(run[0]))
            if windows is None:
                print(
                    f"  {name + ', tracked steps':<58} median {np.median(times[tracked]):6.3f} ms"
                    f"   p99 {np.percentile(times[tracked], 99):6.3f} ms   ({tracked.mean():.1%} "
                    "of steps)"
                )
                if (~tracked).any():
                    print(
                        f"  {name + ', global steps':<58} median "
                        f"{np.median(times[~tracked]):6.3f} ms"
                    )
            else:
                print(
                    f"  {name:<58} median {np.median(times):6.3f} ms   p99 "
                    f"{np.percentile(times, 99):6.3f} ms"
                )


def random_profile(n_places, seed=0, low=0.6, high=1.6):
    """Places of a query whose speed wanders smoothly (a random walk, smoothed over 60 frames
    and scaled into ``[low, high]``)."""
    rng = np.random.default_rng(seed)
    steps = np.convolve(rng.standard_normal(4 * n_places), np.ones(60) / 60, mode="same")
    walk = np.cumsum(steps)
    speed = low + (high - low) * (walk - walk.min()) / (walk.max() - walk.min())
    place = np.r_[0.0, np.cumsum(speed)]
    return place[place <= n_places - 1]


def truth_windows(place, n_reference):
    centre = np.round(place).astype(np.int64)
    start = np.clip(centre - WINDOW // 2, 0, n_reference - WINDOW)
    return np.c_[start, start + WINDOW]


def recall_of(truth, result):
    return np.asarray(truth[np.arange(len(result)), result.reference]).ravel()


def nordland(folder):
    pair = nordland_pair(folder)
    if pair is None:
        print(f"\n(Nordland skipped: no summer/ and winter/ in {folder})")
        return
    winter, summer = pair
    routes = {
        "speed swinging 0.6..1.6 (period 300)": speed_profile(len(summer)),
        "speed wandering 0.6..1.6 (random, seed 0)": random_profile(len(summer)),
    }
    print(
        f"\nNordland half driven at a varying speed: {winter.shape[1]} features, reference "
        f"{len(summer)} summer frames, trailing sequences of {LENGTH}, velocities "
        f"{list(VELOCITIES)}, ground truth within 2 frames"
    )
    options = {"length": LENGTH, "velocities": VELOCITIES}
    with threadpool_limits(1):
        for name, place in routes.items():
            frames = np.clip(np.round(place).astype(np.int64), 0, len(winter) - 1)
            query, truth = winter[frames], _truth(place, len(summer))
            around = sv.OnlineLocalizer(summer, **options).localize(
                query, truth_windows(place, len(summer)), progress=False
            )
            tracked = sv.OnlineLocalizer(summer, prior="track", **options)
            began = time.perf_counter()
            track = tracked.localize(query, progress=False)
            track_ms = 1e3 * (time.perf_counter() - began) / len(query)
            search = sv.OnlineLocalizer(summer, prior="global", **options)
            began = time.perf_counter()
            everywhere = search.localize(query, progress=False)
            global_ms = 1e3 * (time.perf_counter() - began) / len(query)
            correct = recall_of(truth, track)
            on = track.tracked
            losses = int(np.sum(on[:-1] & ~on[1:]))
            first = int(np.argmax(on)) if on.any() else len(on)
            r_truth, r_track = recall_of(truth, around).mean(), correct.mean()
            r_global = recall_of(truth, everywhere).mean()
            print(f"  {name}: {len(query)} query frames")
            print(f"    windows of {WINDOW} around the truth  Recall@1 {r_truth:.3f}")
            print(
                f"    prior='track'                     Recall@1 {r_track:.3f}   "
                f"({100 * (r_track - r_truth):+.1f} points vs the truth's windows, "
                f"{100 * (r_track - r_global):+.1f} vs global; {track_ms:.2f} ms a frame)"
            )
            print(
                f"    prior='global'                    Recall@1 {r_global:.3f}   "
                f"({global_ms:.2f} ms a frame)"
            )
            later = recall_of(truth, around)[first:].mean()
            print(
                f"    the track: {on.mean():.1%} of frames tracked, first locked at frame "
                f"{first}, lost {losses} times; Recall@1 {correct[on].mean():.3f} on tracked "
                f"frames, {correct[~on].mean():.3f} on global ones; after the first lock "
                f"{correct[first:].mean():.3f} (truth windows {later:.3f})"
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=NORDLAND, help="the Nordland folder")
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing (quietest kept)")
    parser.add_argument("--frames", type=int, default=1000, help="timed frames per run")
    parser.add_argument("--no-nordland", action="store_true", help="part 1 only")
    args = parser.parse_args()
    latency(args.repeat, args.frames)
    if not args.no_nordland:
        nordland(args.data)


if __name__ == "__main__":
    main()
