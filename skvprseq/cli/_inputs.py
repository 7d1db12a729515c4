"""What the commands read: the traverses, the ground truth, the positions and the prior windows.

Arrays go to the library as they were loaded: in the file's own dtype, memory-mapped where
the file allows, so that the command line and the Python API give the same answers.
"""

import warnings

from ._errors import CommandError


def descriptors(args, which):
    """The ``which`` ("query" or "reference") traverse of ``--which`` or ``--which-images``."""
    from ..datasets import load_descriptors

    path, key, images = (
        getattr(args, which),
        getattr(args, f"{which}_key"),
        getattr(args, f"{which}_images"),
    )
    if path is not None and images is not None:
        raise CommandError(f"give --{which} or --{which}-images, not both")
    if images is not None:
        from ._descriptors import describe_images

        return describe_images(args, which, images)
    if path is not None:
        if getattr(args, "descriptor", None) is not None:
            raise CommandError(
                f"--descriptor describes folders of images, but --{which} is a file of "
                f"descriptors: give --{which}-images DIR, or leave --descriptor out"
            )
        return load_descriptors(path, key=key)
    return None


def traverses(args, *, need_reference):
    """``(query, reference, similarity, n_query, n_reference)``; any of the first three may be
    None where the others stand in for it."""
    query = descriptors(args, "query")
    reference = descriptors(args, "reference")
    similarity = None
    if args.similarity is not None:
        from ..datasets import load_descriptors

        similarity = load_descriptors(args.similarity, key=args.similarity_key)
    if similarity is None and (query is None or reference is None):
        raise CommandError(
            "give the query and reference traverses (--query/--reference files or "
            "--query-images/--reference-images folders), or --similarity"
        )
    if need_reference and reference is None:
        raise CommandError(
            f"{args.command} needs --reference or --reference-images: the model reads them"
        )
    if similarity is not None:
        n_query, n_reference = similarity.shape
    else:
        n_query, n_reference = len(query), len(reference)
    return query, reference, similarity, n_query, n_reference


def positions(args, n_query, n_reference):
    """The query and reference positions of ``--query-positions``/``--reference-positions``,
    checked against the traverses; None without them."""
    from ..datasets import load_positions

    given = [args.query_positions, args.reference_positions]
    if all(value is None for value in given):
        return None
    if any(value is None for value in given):
        raise CommandError("positions need both --query-positions and --reference-positions")
    query_xy = load_positions(args.query_positions)
    reference_xy = load_positions(args.reference_positions)
    if (len(query_xy), len(reference_xy)) != (n_query, n_reference):
        raise CommandError(
            f"the position files give {len(query_xy)} query and {len(reference_xy)} reference "
            f"positions, but the traverses have {n_query} and {n_reference} frames"
        )
    return query_xy, reference_xy


def resampled(args, xy, n_query, n_reference):
    """The frames each traverse keeps with ``--resample`` (``(query, reference)`` index
    arrays), or None without it."""
    from ..engine import resample_by_distance

    if args.resample is None:
        return None
    if xy is None:
        raise CommandError(
            "--resample thins the traverses by their positions: give --query-positions and "
            "--reference-positions"
        )
    kept = tuple(resample_by_distance(positions, args.resample) for positions in xy)
    least = _least_window(args)
    for name, frames, total in zip(("query", "reference"), kept, (n_query, n_reference)):
        if len(frames) < least:
            raise CommandError(
                f"--resample {args.resample:g} keeps {len(frames)} of the {total} {name} frames, "
                f"fewer than one window of --chunk-size {least}: give a smaller spacing"
            )
    return kept


def _least_window(args):
    """The fewest frames a thinned traverse must keep: one window of --chunk-size, by default
    sweep's 75 and, where demo and evaluate choose the chunks, their smallest choice; one
    frame for localize, which has no chunks."""
    from ..evaluation._chunk_sizing import DEFAULT_CHUNK_SIZE, MIN_CHUNK_SIZE
    from ._options import PROTOCOL

    if not hasattr(args, "chunk_size"):
        return 1
    if args.chunk_size is not None:
        return args.chunk_size
    chosen = args.command in PROTOCOL and args.step is None
    return MIN_CHUNK_SIZE if chosen else DEFAULT_CHUNK_SIZE


def thin(kept, query_side, reference_side):
    """A query-side and a reference-side array (traverses or positions) restricted to the
    frames --resample keeps; unchanged without it (None stays None)."""
    if kept is None:
        return query_side, reference_side
    return tuple(
        None if array is None else array[frames]
        for array, frames in zip((query_side, reference_side), kept)
    )


def file_or_tolerance_truth(args, n_query, n_reference, kept=None):
    """The ground truth of --ground-truth FILE or --tolerance T (of the frames ``kept`` by
    --resample), or None without either."""
    from ..datasets import load_ground_truth
    from ..engine import ground_truth_from_tolerance

    if args.ground_truth is not None and args.tolerance is not None:
        raise CommandError("give at most one ground truth: --ground-truth FILE or --tolerance T")
    if args.ground_truth is not None:
        truth = load_ground_truth(
            args.ground_truth,
            n_query,
            n_reference,
            key=args.ground_truth_key,
            allow_pickle=args.allow_pickle,
        )
        return truth if kept is None else truth[kept[0]][:, kept[1]]
    if args.tolerance is None:
        return None
    if kept is not None:
        raise CommandError(
            "--tolerance assumes frame-aligned traverses, which --resample changes: give the "
            "ground truth as --ground-truth FILE or by the positions with --radius"
        )
    if args.tolerance >= max(n_query, n_reference):
        raise CommandError(
            f"--tolerance {args.tolerance} is not below the {max(n_query, n_reference)} frames "
            "of the traverses: every reference would match every query"
        )
    return ground_truth_from_tolerance(n_query, n_reference, tolerance=args.tolerance)


def ground_truth(args, n_query, n_reference, xy=None, kept=None):
    """The one ground truth of evaluate and sweep: a file, a tolerance or the positions ``xy``
    with --radius (``n_query`` and ``n_reference`` count the frames before --resample)."""
    from ..engine import ground_truth_from_positions
    from ..engine._ground_truth import EVERY_PAIR_WITHIN

    given = [args.ground_truth is not None, args.tolerance is not None, args.radius is not None]
    if sum(given) != 1:
        raise CommandError(
            "give exactly one ground truth: --ground-truth FILE, --tolerance T, or "
            "--query-positions/--reference-positions with --radius"
        )
    truth = file_or_tolerance_truth(args, n_query, n_reference, kept)
    if truth is not None:
        return truth
    if xy is None:
        raise CommandError("--radius needs --query-positions and --reference-positions")
    with warnings.catch_warnings():
        # Refused below, as a tolerance past both traverses is: not also warned.
        warnings.filterwarnings("ignore", f".*{EVERY_PAIR_WITHIN}", UserWarning)
        truth = ground_truth_from_positions(*xy, radius=args.radius)
    if truth.nnz == truth.shape[0] * truth.shape[1] > 1:
        raise CommandError(
            f"--radius {args.radius:g} {EVERY_PAIR_WITHIN}: every reference would match every query"
        )
    return truth


def check_window_fits(args, n_query, n_reference):
    """Refuse windows of ``--chunk-size`` query frames whose ``round(chunk_size * ref_scale)``
    reference frames the reference traverse cannot hold, naming the options: the library
    would name its parameters (``size``), which the command line spells otherwise."""
    from ..engine._chunks import largest_size, window_fits
    from ..evaluation._chunk_sizing import chunk_geometry
    from ..evaluation._splits import PAPER_FRACTIONS

    # Without --chunk-size and --step, the chunks the command will choose for the route.
    size, _, _ = chunk_geometry(n_query, args.chunk_size, args.step, PAPER_FRACTIONS)
    scale = args.ref_scale
    if size > n_query or window_fits(size, n_reference, scale):
        return  # fits, or the query side's own message says what is wrong
    largest = largest_size(n_query, n_reference, scale)
    fix = (
        f"give a --chunk-size of at most {largest}"
        if largest
        else "not even one query frame's window fits: give a smaller --ref-scale"
    )
    raise CommandError(
        f"--chunk-size {size} at --ref-scale {scale:g} asks for {size * scale:g} reference "
        f"frames per window, more than the reference traverse's {n_reference}; {fix}"
    )


def windows_kind(args, xy):
    """``--windows``, checked against the inputs; by default linear (localize: positions when
    position files are given)."""
    kind = args.windows
    if kind is None:
        kind = "positions" if args.command == "localize" and xy is not None else "linear"
    if kind == "positions" and xy is None:
        raise CommandError("--windows positions needs --query-positions and --reference-positions")
    if kind == "ground-truth" and args.command == "localize":
        raise CommandError(
            "localize has no ground-truth windows (a robot has no ground truth): give "
            "--windows tracked (its own track), linear with --window M, or positions"
        )
    if kind in ("tracked", "global") and args.command == "sweep":
        raise CommandError(
            f"--windows {kind} runs a localizer over the route: evaluate calibrates inside "
            "those windows, sweep takes linear, ground-truth or positions"
        )
    return kind


def prior_radius(args):
    """The position prior's radius: --prior-radius, else --radius (its meaning before the
    prior had its own option)."""
    return args.prior_radius if args.prior_radius is not None else args.radius


def prior_windows(args, n_query, n_reference, xy):
    """The window of each query of localize: ``--window M`` or the positions' windows; None
    for the localizer's own prior (``--windows tracked`` or ``global``)."""
    from ..engine import aligned_windows, windows_from_positions

    kind = windows_kind(args, xy)
    if kind in ("tracked", "global"):
        if args.prior_radius is not None:
            raise CommandError(f"--prior-radius is a position prior: leave it out with {kind}")
        if kind == "global" and args.window is not None:
            raise CommandError("--window M sizes a tracked window: leave it out with global")
        return None
    if args.prior_radius is not None and xy is None:
        raise CommandError("--prior-radius needs --query-positions and --reference-positions")
    if args.radius is not None and xy is None:
        if args.window is not None:
            raise CommandError(
                "give one prior: --window M, or --query-positions/--reference-positions with "
                "--radius"
            )
        raise CommandError("positions need --query-positions and --reference-positions")
    if kind == "linear":
        if args.window is None:
            raise CommandError(
                "give one prior: --window M, or --query-positions/--reference-positions with "
                "--radius"
            )
        return aligned_windows(n_query, n_reference, size=args.window, ref_scale=args.ref_scale)
    if args.window is not None:
        raise CommandError("--window M is a linear prior: leave it out with --windows positions")
    if prior_radius(args) is None:
        raise CommandError("a position prior needs --prior-radius")
    return windows_from_positions(*xy, radius=prior_radius(args), outside=args.outside)
