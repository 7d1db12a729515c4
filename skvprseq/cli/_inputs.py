"""What the commands read: the traverses, the ground truth, the positions and the prior windows.

Arrays go to the library as they were loaded: in the file's own dtype, memory-mapped where
the file allows, so that the command line and the Python API give the same answers.
"""

from ._errors import CommandError


def descriptors(args, which):
    """The ``which`` ("query" or "reference") traverse of ``--which`` or ``--which-images``."""
    from ..datasets import load_descriptors, load_image_folder

    path, key, images = (
        getattr(args, which),
        getattr(args, f"{which}_key"),
        getattr(args, f"{which}_images"),
    )
    if path is not None and images is not None:
        raise CommandError(f"give --{which} or --{which}-images, not both")
    if images is not None:
        from .. import PatchNormalizedThumbnail

        return PatchNormalizedThumbnail().fit_transform(load_image_folder(images))
    if path is not None:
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
    """The query and reference positions of ``--query-positions``/``--reference-positions``
    (with ``--radius``), checked against the traverses; None without any of the three."""
    from ..datasets import load_positions

    given = [args.query_positions, args.reference_positions, args.radius]
    if all(value is None for value in given):
        return None
    if any(value is None for value in given):
        raise CommandError("positions need --query-positions, --reference-positions and --radius")
    query_xy = load_positions(args.query_positions)
    reference_xy = load_positions(args.reference_positions)
    if (len(query_xy), len(reference_xy)) != (n_query, n_reference):
        raise CommandError(
            f"the position files give {len(query_xy)} query and {len(reference_xy)} reference "
            f"positions, but the traverses have {n_query} and {n_reference} frames"
        )
    return query_xy, reference_xy


def file_or_tolerance_truth(args, n_query, n_reference):
    """The ground truth of --ground-truth FILE or --tolerance T, or None without either."""
    from ..datasets import load_ground_truth
    from ..engine import ground_truth_from_tolerance

    if args.ground_truth is not None and args.tolerance is not None:
        raise CommandError("give at most one ground truth: --ground-truth FILE or --tolerance T")
    if args.ground_truth is not None:
        return load_ground_truth(
            args.ground_truth,
            n_query,
            n_reference,
            key=args.ground_truth_key,
            allow_pickle=args.allow_pickle,
        )
    if args.tolerance is None:
        return None
    if args.tolerance >= max(n_query, n_reference):
        raise CommandError(
            f"--tolerance {args.tolerance} is not below the {max(n_query, n_reference)} frames "
            "of the traverses: every reference would match every query"
        )
    return ground_truth_from_tolerance(n_query, n_reference, tolerance=args.tolerance)


def ground_truth(args, n_query, n_reference):
    """The one ground truth of evaluate and sweep: a file, a tolerance or positions."""
    from ..engine import ground_truth_from_positions

    given = [
        args.ground_truth is not None,
        args.tolerance is not None,
        args.query_positions is not None or args.reference_positions is not None,
    ]
    if sum(given) != 1:
        raise CommandError(
            "give exactly one ground truth: --ground-truth FILE, --tolerance T, or "
            "--query-positions/--reference-positions with --radius"
        )
    truth = file_or_tolerance_truth(args, n_query, n_reference)
    if truth is not None:
        return truth
    query_xy, reference_xy = positions(args, n_query, n_reference)
    return ground_truth_from_positions(query_xy, reference_xy, radius=args.radius)


def prior_windows(args, n_query, n_reference):
    """The window of each query of localize: ``--window M`` or the positions' windows."""
    from ..engine import aligned_windows, windows_from_positions

    position_options = (args.query_positions, args.reference_positions, args.radius)
    if (args.window is None) == all(value is None for value in position_options):
        raise CommandError(
            "give one prior: --window M, or --query-positions/--reference-positions with --radius"
        )
    if args.window is not None:
        return aligned_windows(n_query, n_reference, size=args.window, ref_scale=args.ref_scale)
    query_xy, reference_xy = positions(args, n_query, n_reference)
    return windows_from_positions(query_xy, reference_xy, radius=args.radius, outside=args.outside)
