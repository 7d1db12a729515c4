"""The ``skvprseq`` command: the paper's protocol from a terminal (demo, evaluate, sweep), and
online localization of a traverse (localize)."""

import argparse
import csv
import os
import shutil
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from ._validation import check_finite
from .engine import ground_truth_from_tolerance, make_chunks, sequence_sweep
from .engine._grid import DEFAULT_LENGTHS

FIGURES = {
    "recall_sweep.png": "recall vs sequence length per chunk (paper Fig. 2a)",
    "required_lengths.png": "required length per chunk (paper Fig. 2b)",
    "ami_scores.png": "AMI score per feature and the threshold (paper Fig. 3a)",
    "operating_curve.png": "Sects % of fixed lengths, with every method (RobotCar-Dusk figure)",
    "length_profile.png": "predicted length along the test route (paper Fig. 1)",
    "length_profile_adaptive.png": "per-query lengths of Adaptive (query) along the test route",
}


class CommandError(Exception):
    """A problem with the user's input, reported as one line."""


def _lengths(text):
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers such as 1,3,5, got {text!r}"
        ) from None
    return values


def _fraction(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}") from None
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}")
    return value


def _add_target(parser, help, *, required=False):
    parser.add_argument(
        "--target-recall", type=_fraction, required=required, metavar="T", help=help
    )


def _add_sweep_options(parser):
    group = parser.add_argument_group("chunks and sweep")
    group.add_argument(
        "--chunk-size",
        type=int,
        default=75,
        metavar="M",
        help="query frames per coarse-position-prior window (default: 75)",
    )
    group.add_argument(
        "--step",
        type=int,
        default=5,
        metavar="S",
        help="frames between consecutive window starts (default: 5, as the paper's Table I)",
    )
    group.add_argument(
        "--ref-scale",
        type=float,
        default=1.0,
        metavar="F",
        help="reference frames per query frame, when the traverses were sampled at "
        "different rates (default: 1.0)",
    )
    group.add_argument(
        "--lengths",
        type=_lengths,
        default=list(DEFAULT_LENGTHS),
        metavar="L1,L2,...",
        help="sequence lengths to sweep, increasing; must start at 1 for evaluate "
        "(default: 1,3,...,21)",
    )
    group.add_argument(
        "--alignment",
        choices=["centered", "trailing"],
        default="centered",
        help="centered sequences (offline evaluation, the default) or trailing ones "
        "(only past frames, as online use)",
    )
    group.add_argument(
        "--metric",
        choices=["cosine", "euclidean"],
        default="cosine",
        help="frame similarity for descriptors (default: cosine); ignored with --similarity",
    )


def _add_output_options(parser, command):
    group = parser.add_argument_group("output and execution")
    group.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help=f"folder for the report and figures; must not exist or be empty "
        f"(default: a new folder skvprseq-{command}-<date-time> here)",
    )
    group.add_argument(
        "--no-progress", action="store_true", help="hide the progress bars (shown on a terminal)"
    )
    group.add_argument(
        "--n-jobs",
        type=int,
        metavar="N",
        help="parallel threads for the sweep and fits while tuning; -1: every core (default: 1)",
    )


def _add_traverse_options(parser):
    data = parser.add_argument_group(
        "traverses", "descriptor files (.npy, .npz, .mat, .h5) or folders of images, in route order"
    )
    data.add_argument("--query", type=Path, metavar="FILE", help="query descriptors")
    data.add_argument("--reference", type=Path, metavar="FILE", help="reference descriptors")
    data.add_argument("--query-key", metavar="KEY", help="array name in a .npz/.mat/.h5 query file")
    data.add_argument(
        "--reference-key", metavar="KEY", help="array name in a .npz/.mat/.h5 reference file"
    )
    data.add_argument(
        "--query-images",
        type=Path,
        metavar="DIR",
        help="folder of query images (described by patch-normalized thumbnails)",
    )
    data.add_argument(
        "--reference-images", type=Path, metavar="DIR", help="folder of reference images"
    )
    return data


def _add_ground_truth_options(parser, description):
    truth = parser.add_argument_group("ground truth", description)
    truth.add_argument(
        "--ground-truth",
        type=Path,
        metavar="FILE",
        help="(query, reference) pairs, a boolean matrix or the VPR-Bench (n, 2) object array "
        "(.npy, .npz, .mat, .csv)",
    )
    truth.add_argument("--ground-truth-key", metavar="KEY", help="array name in the file")
    truth.add_argument(
        "--allow-pickle",
        action="store_true",
        help="allow a pickled ground-truth file (the VPR-Bench object array); loading a pickle "
        "runs code: only for files you trust",
    )
    truth.add_argument(
        "--tolerance",
        type=int,
        metavar="T",
        help="index-aligned traverses: query i matches references |i - j| <= T",
    )
    return truth


def _add_data_options(parser, *, need_reference):
    data = _add_traverse_options(parser)
    similarity_help = "precomputed (n_query, n_reference) similarity matrix, higher = better"
    if need_reference:
        similarity_help += "; the model still needs --reference or --reference-images"
    data.add_argument("--similarity", type=Path, metavar="FILE", help=similarity_help)
    data.add_argument("--similarity-key", metavar="KEY", help="array name in the similarity file")

    truth = _add_ground_truth_options(
        parser, "one of: a file, a frame tolerance, or position files with a radius"
    )
    truth.add_argument("--query-positions", type=Path, metavar="CSV", help="query x, y per frame")
    truth.add_argument(
        "--reference-positions", type=Path, metavar="CSV", help="reference x, y per frame"
    )
    truth.add_argument(
        "--radius", type=float, metavar="R", help="match radius for position files (same unit)"
    )


def _add_localize_options(parser):
    _add_traverse_options(parser)
    length = parser.add_argument_group("length", "one of: a saved model, or a fixed length")
    length.add_argument(
        "--model",
        type=Path,
        metavar="DIR",
        help="a folder from save_localizer (its selector and settings), or from save_modulator "
        "(a SeqLengthModulator or FixedSeqLength, with --metric and --exclusion)",
    )
    length.add_argument("--length", type=int, metavar="L", help="a fixed sequence length")
    length.add_argument(
        "--metric",
        choices=["cosine", "euclidean"],
        help="frame similarity (default: the saved localizer's, else cosine)",
    )
    length.add_argument(
        "--exclusion",
        type=int,
        metavar="E",
        help="candidates within E frames of the best one are not its rivals in the confidence "
        "(default: the saved localizer's, else 2)",
    )
    prior = parser.add_argument_group(
        "prior",
        "the window of candidate reference frames of each query: --window, or position files "
        "with --radius",
    )
    prior.add_argument(
        "--window",
        type=int,
        metavar="M",
        help="a window of M reference frames centred on each query's index-aligned reference "
        "frame floor(i * ref_scale), shifted to stay inside the reference traverse near its "
        "ends (the paper's windows hold 75)",
    )
    prior.add_argument(
        "--ref-scale",
        type=float,
        default=1.0,
        metavar="F",
        help="reference frames per query frame, for --window (default: 1.0)",
    )
    prior.add_argument(
        "--query-positions", type=Path, metavar="CSV", help="query x, y per frame (e.g. GPS)"
    )
    prior.add_argument(
        "--reference-positions", type=Path, metavar="CSV", help="reference x, y per frame"
    )
    prior.add_argument(
        "--radius",
        type=float,
        metavar="R",
        help="a query's window is the run of consecutive reference frames within R of its "
        "position (same unit) around its nearest one",
    )
    prior.add_argument(
        "--outside",
        choices=["raise", "nearest"],
        default="raise",
        help="a query with no reference frame within R: stop with an error (raise, the "
        "default), or use the window of its nearest reference frame",
    )
    _add_ground_truth_options(
        parser, "optional, for Recall@1 and the correct column: a file or a frame tolerance"
    )
    output = parser.add_argument_group("output")
    output.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="folder for matches.csv; must not exist or be empty (default: a new folder "
        "skvprseq-localize-<date-time> here)",
    )
    output.add_argument(
        "--no-progress", action="store_true", help="hide the progress bar (shown on a terminal)"
    )


def _add_model_options(parser):
    group = parser.add_argument_group("model")
    group.add_argument(
        "--seed", type=int, default=0, metavar="S", help="random seed of the networks (0)"
    )
    group.add_argument(
        "--no-tune",
        action="store_true",
        help="keep the paper's loss asymmetry (gamma=0.01) instead of the protocol's gamma=0.3",
    )
    group.add_argument(
        "--no-ablation", action="store_true", help="skip Ours without feature selection"
    )
    group.add_argument(
        "--coverage",
        type=_fraction,
        metavar="C",
        help="also calibrate Fixed, Ours and Adaptive on the calibration chunks so that a "
        "share C of the chunks meets the target, and report what the test part achieved",
    )


def build_parser():
    parser = argparse.ArgumentParser(
        prog="skvprseq",
        description="Learn, per place, how long a visual place recognition sequence must be to "
        "reach a target Recall@1 (Malone et al., IROS 2024).",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    demo = commands.add_parser(
        "demo",
        help="the whole protocol on a built-in synthetic traverse pair",
        description="Generate a synthetic traverse pair, run the paper's protocol on it (sweep, "
        "30/20/50 split, fit, test), print the report table, and write the figures and "
        "report.json.",
    )
    world = demo.add_argument_group("synthetic pair")
    world.add_argument(
        "--frames", type=int, default=6000, metavar="N", help="frames per traverse (6000)"
    )
    world.add_argument(
        "--features", type=int, default=1024, metavar="N", help="descriptor size (1024)"
    )
    world.add_argument(
        "--difficulty",
        choices=["easy", "medium", "hard"],
        default="medium",
        help="query conditions (default: medium)",
    )
    world.add_argument(
        "--pair-seed", type=int, default=0, metavar="S", help="random seed of the pair (0)"
    )
    _add_target(
        world, "target Recall@1 (default: the pair's recommended target for the difficulty)"
    )
    _add_sweep_options(demo)
    _add_model_options(demo)
    _add_output_options(demo, "demo")

    evaluate = commands.add_parser(
        "evaluate",
        help="the whole protocol on your traverse pair",
        description="Run the paper's protocol on your traverse pair: sweep the lengths in every "
        "window, calibrate on the first 50%% of the route (30%% train, 20%% validation), test "
        "on the rest, print the table, and write the figures and report.json.",
    )
    _add_data_options(evaluate, need_reference=True)
    _add_target(evaluate, "target Recall@1, in (0, 1]", required=True)
    _add_sweep_options(evaluate)
    _add_model_options(evaluate)
    _add_output_options(evaluate, "evaluate")

    sweep = commands.add_parser(
        "sweep",
        help="the sweep alone, to choose a target recall",
        description="Sweep sequence lengths in every window and plot recall per chunk (Fig. 2a) "
        "and, with --target-recall, the required length per chunk (Fig. 2b).",
    )
    _add_data_options(sweep, need_reference=False)
    _add_target(sweep, "target Recall@1 to draw and label chunks with")
    _add_sweep_options(sweep)
    _add_output_options(sweep, "sweep")

    localize = commands.add_parser(
        "localize",
        help="localize a query traverse online, frame by frame",
        description="Stream the query traverse through an online localizer: each frame is "
        "matched by a trailing sequence (itself and the frames before it) against the "
        "reference frames of its prior window, with the length of a saved model or a fixed "
        "length. Writes matches.csv (query, match, length, confidence, score and, with ground "
        "truth, correct) and prints Recall@1, the median length and the frames per second.",
    )
    _add_localize_options(localize)
    return parser


class _Output:
    """The output folder of a command: claimed at the start, kept only if the command succeeds.

    Claiming creates the folder (``mkdir`` fails if another run made it first) or, for an
    existing empty folder, a marker file in it, created exclusively: of two runs given the
    same ``--out``, one stops at once, before any work. Creating the marker also shows the
    folder is writable. If the command fails or is interrupted, everything written in the
    folder goes (and the folder, if the command created it), so a run leaves a complete
    result or nothing.
    """

    MARKER = ".skvprseq-running"

    def __init__(self, out, command):
        self.requested, self.command = out, command

    def _claim(self, folder):
        created = False
        try:
            folder.mkdir(parents=True)
            created = True
        except FileExistsError:
            if not folder.is_dir() or any(folder.iterdir()):
                return None
        try:
            os.close(os.open(folder / self.MARKER, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return None  # another run claimed it in the meantime
        except OSError as error:
            if created:
                folder.rmdir()
            raise CommandError(f"cannot write in the output folder {folder}: {error}") from None
        self.created = created
        return folder

    def __enter__(self):
        if self.requested is not None:
            self.folder = self._claim(Path(self.requested))
            if self.folder is None:
                raise CommandError(
                    f"output folder {self.requested} already exists and is not empty, or "
                    "another run is writing it; choose another --out (nothing is overwritten)"
                )
            return self.folder
        stamp = f"skvprseq-{self.command}-{time.strftime('%Y%m%d-%H%M%S')}"
        for suffix in ("", *(f"-{n}" for n in range(2, 100))):
            self.folder = self._claim(Path(stamp + suffix))
            if self.folder is not None:
                return self.folder
        raise CommandError(f"could not create an output folder {stamp}-N; pass --out")

    def __exit__(self, kind, error, traceback):
        (self.folder / self.MARKER).unlink(missing_ok=True)
        if kind is not None:
            if self.created:
                shutil.rmtree(self.folder, ignore_errors=True)
            else:
                for item in self.folder.iterdir():
                    shutil.rmtree(item) if item.is_dir() else item.unlink()
        return False


def _descriptors(args, which):
    from .datasets import load_descriptors, load_image_folder

    path, key, images = (
        getattr(args, which),
        getattr(args, f"{which}_key"),
        getattr(args, f"{which}_images"),
    )
    if path is not None and images is not None:
        raise CommandError(f"give --{which} or --{which}-images, not both")
    if images is not None:
        from .datasets._descriptors import PatchNormalizedThumbnail

        return PatchNormalizedThumbnail().fit_transform(load_image_folder(images))
    if path is not None:
        return load_descriptors(path, key=key)
    return None


def _traverses(args, *, need_reference):
    query = _descriptors(args, "query")
    reference = _descriptors(args, "reference")
    similarity = None
    if args.similarity is not None:
        from .datasets import load_descriptors

        similarity = load_descriptors(args.similarity, key=args.similarity_key)
    if similarity is None and (query is None or reference is None):
        raise CommandError(
            "give the query and reference traverses (--query/--reference files or "
            "--query-images/--reference-images folders), or --similarity"
        )
    if need_reference and reference is None:
        raise CommandError("evaluate needs --reference or --reference-images: the model reads them")
    if similarity is not None:
        n_query, n_reference = similarity.shape
    else:
        n_query, n_reference = len(query), len(reference)
    return query, reference, similarity, n_query, n_reference


def _file_or_tolerance_truth(args, n_query, n_reference):
    """The ground truth of --ground-truth FILE or --tolerance T, or None without either."""
    from .datasets import load_ground_truth

    if args.ground_truth is not None:
        return load_ground_truth(
            args.ground_truth,
            n_query,
            n_reference,
            key=args.ground_truth_key,
            allow_pickle=args.allow_pickle,
        )
    if args.tolerance is not None:
        return ground_truth_from_tolerance(n_query, n_reference, tolerance=args.tolerance)
    return None


def _ground_truth(args, n_query, n_reference):
    from .datasets import ground_truth_from_position_files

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
    truth = _file_or_tolerance_truth(args, n_query, n_reference)
    if truth is not None:
        return truth
    if args.query_positions is None or args.reference_positions is None or args.radius is None:
        raise CommandError(
            "position ground truth needs --query-positions, --reference-positions and --radius"
        )
    truth = ground_truth_from_position_files(
        args.query_positions, args.reference_positions, radius=args.radius
    )
    if truth.shape != (n_query, n_reference):
        raise CommandError(
            f"the position files give {truth.shape[0]} query and {truth.shape[1]} reference "
            f"positions, but the traverses have {n_query} and {n_reference} frames"
        )
    return truth


def _progress(args):
    return False if args.no_progress else None


def _sweep(args, query, reference, similarity, ground_truth, n_query, n_reference):
    chunks = make_chunks(
        n_query,
        size=args.chunk_size,
        step=args.step,
        n_reference=n_reference,
        ref_scale=args.ref_scale,
    )
    return sequence_sweep(
        query,
        reference,
        ground_truth,
        chunks,
        lengths=args.lengths,
        metric=args.metric,
        alignment=args.alignment,
        similarity=similarity,
        n_jobs=args.n_jobs,
        progress=_progress(args),
    )


def _protocol(args, query, reference, ground_truth, *, target_recall, similarity=None, name=""):
    """The paper's protocol with the command line's options."""
    from .evaluation import paper_protocol  # scikit-learn loads here, not for --help

    options = {} if not args.no_tune else {"param_grid": None}
    return paper_protocol(
        query,
        reference,
        ground_truth,
        target_recall=target_recall,
        chunk_size=args.chunk_size,
        step=args.step,
        ref_scale=args.ref_scale,
        lengths=args.lengths,
        metric=args.metric,
        alignment=args.alignment,
        similarity=similarity,
        ablation=not args.no_ablation,
        coverage=args.coverage,
        random_state=args.seed,
        n_jobs=args.n_jobs,
        progress=_progress(args),
        name=name,
        **options,
    )


def _save_sweep(out, sweep):
    np.savez(
        out / "sweep.npz",
        recall=sweep.recall,
        lengths=sweep.lengths,
        query_start=sweep.chunks.query_start,
        reference_start=sweep.chunks.reference_start,
    )


def _figures(out, sweep, target_recall, report=None):
    """Write the figures; without matplotlib, say so and carry on."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print('figures skipped: matplotlib is missing (pip install "skvprseq[plot]")')
        return []
    from . import plotting

    displays = {
        "recall_sweep.png": plotting.RecallSweepDisplay.from_sweep(
            sweep, target_recall=target_recall
        )
    }
    if target_recall is not None:
        displays["required_lengths.png"] = plotting.RequiredLengthDisplay.from_sweep(
            sweep, target_recall=target_recall
        )
    if report is not None:
        try:
            displays["ami_scores.png"] = plotting.AMIScoresDisplay.from_estimator(report.model)
        except TypeError:
            pass  # the model has no feature selection
        displays["operating_curve.png"] = plotting.OperatingCurveDisplay.from_report(report)
        displays["length_profile.png"] = plotting.LengthProfileDisplay.from_report(report)
        if "Adaptive (query)" in report.test_lengths:
            displays["length_profile_adaptive.png"] = plotting.LengthProfileDisplay.from_report(
                report, method="Adaptive (query)"
            )
    for name, display in displays.items():
        display.figure_.savefig(out / name, dpi=150, bbox_inches="tight")
        plt.close(display.figure_)
    return list(displays)


def _write_report(out, report):
    report.to_json(out / "report.json")
    (out / "report.md").write_text(report.to_markdown(), encoding="utf-8")
    _save_sweep(out, report.sweep)
    written = [
        "report.json",
        "report.md",
        "sweep.npz",
        *_figures(out, report.sweep, report.target_recall, report),
    ]
    print(report)
    print(f"\nwrote {', '.join(written)} to {out}/")
    return 0


def _run_demo(args):
    from .datasets import make_traverse_pair

    if args.frames < args.chunk_size:
        raise CommandError(
            f"--frames {args.frames} is too few for windows of --chunk-size {args.chunk_size} "
            "frames: give more --frames (the default is 6000) or a smaller --chunk-size"
        )
    pair = make_traverse_pair(
        n_frames=args.frames,
        n_features=args.features,
        difficulty=args.difficulty,
        random_state=args.pair_seed,
    )
    target_recall = args.target_recall or pair.recommended_target_recall
    print(
        f"synthetic pair: {args.frames} frames x {args.features} features, {args.difficulty} "
        f"conditions, seed {args.pair_seed}; target Recall@1 {target_recall:g}"
    )
    with _Output(args.out, "demo") as out:
        report = _protocol(
            args,
            pair.query,
            pair.reference,
            pair.ground_truth,
            target_recall=target_recall,
            name=f"synthetic pair ({args.difficulty})",
        )
        return _write_report(out, report)


def _run_evaluate(args):
    with _Output(args.out, "evaluate") as out:
        query, reference, similarity, n_query, n_reference = _traverses(args, need_reference=True)
        ground_truth = _ground_truth(args, n_query, n_reference)
        report = _protocol(
            args,
            query,
            reference,
            ground_truth,
            target_recall=args.target_recall,
            similarity=similarity,
        )
        return _write_report(out, report)


def _run_sweep(args):
    with _Output(args.out, "sweep") as out:
        query, reference, similarity, n_query, n_reference = _traverses(args, need_reference=False)
        ground_truth = _ground_truth(args, n_query, n_reference)
        sweep = _sweep(args, query, reference, similarity, ground_truth, n_query, n_reference)
        _save_sweep(out, sweep)
        written = ["sweep.npz", *_figures(out, sweep, args.target_recall)]
    print(f"{len(sweep.recall)} chunks of {sweep.chunks.query_size} frames")
    header = "length  mean Recall@1  median"
    if args.target_recall is not None:
        header += f"  % chunks >= {args.target_recall:g}"
    print(header)
    for column, length in enumerate(sweep.lengths):
        values = sweep.recall[:, column]
        line = f"{length:6d}  {values.mean():13.3f}  {np.median(values):6.3f}"
        if args.target_recall is not None:
            line += f"  {100 * (values >= args.target_recall).mean():16.1f}"
        print(line)
    if args.target_recall is not None:
        required = sweep.required_lengths(args.target_recall)
        reached = (sweep.recall >= args.target_recall).any(axis=1).mean()
        print(
            f"\n{100 * reached:.1f} % of chunks reach {args.target_recall:g} at some length; "
            f"median required length {np.median(required):g}"
        )
    print(f"\nwrote {', '.join(written)} to {out}/")
    return 0


# Query frames per call of OnlineLocalizer.localize while streaming: the progress bar and the
# CSV advance this often.
_STREAM_BLOCK = 256


def _localizer(args, reference):
    from .model import load_modulator
    from .online import OnlineLocalizer, load_localizer

    if (args.model is None) == (args.length is None):
        raise CommandError("give --model DIR (a saved localizer or modulator) or --length L")
    settings = {
        "metric": args.metric or "cosine",
        "exclusion": 2 if args.exclusion is None else args.exclusion,
    }
    if args.length is not None:
        return OnlineLocalizer(reference, length=args.length, **settings)
    try:
        localizer = load_localizer(args.model, reference)
    except FileNotFoundError:
        try:
            selector = load_modulator(args.model)
        except FileNotFoundError:
            raise CommandError(
                f"--model {args.model} is not a folder from save_localizer or save_modulator"
            ) from None
        return OnlineLocalizer(reference, selector=selector, lengths=selector.lengths_, **settings)
    for option in ("metric", "exclusion"):
        given, saved = getattr(args, option), getattr(localizer, option)
        if given is not None and given != saved:
            raise CommandError(
                f"--{option} {given} differs from the saved localizer's {saved!r}; leave it out"
            )
    return localizer


def _prior_windows(args, n_query, n_reference):
    from .datasets import load_positions
    from .engine import aligned_windows, windows_from_positions

    positions = [args.query_positions, args.reference_positions, args.radius]
    if (args.window is None) == all(value is None for value in positions):
        raise CommandError(
            "give one prior: --window M, or --query-positions/--reference-positions with --radius"
        )
    if args.window is not None:
        return aligned_windows(n_query, n_reference, size=args.window, ref_scale=args.ref_scale)
    if any(value is None for value in positions):
        raise CommandError(
            "a position prior needs --query-positions, --reference-positions and --radius"
        )
    query_xy = load_positions(args.query_positions)
    reference_xy = load_positions(args.reference_positions)
    if (len(query_xy), len(reference_xy)) != (n_query, n_reference):
        raise CommandError(
            f"the position files give {len(query_xy)} query and {len(reference_xy)} reference "
            f"positions, but the traverses have {n_query} and {n_reference} frames"
        )
    return windows_from_positions(query_xy, reference_xy, radius=args.radius, outside=args.outside)


def _optional_ground_truth(args, n_query, n_reference):
    if args.ground_truth is not None and args.tolerance is not None:
        raise CommandError("give at most one ground truth: --ground-truth FILE or --tolerance T")
    return _file_or_tolerance_truth(args, n_query, n_reference)


def _stream(args, localizer, query, windows, truth, out):
    """Localize the query traverse block by block, writing matches.csv as it goes."""
    from tqdm.auto import tqdm

    n_query = len(query)
    lengths, hits, elapsed = [], [], 0.0
    with (
        (out / "matches.csv").open("w", encoding="utf-8", newline="") as file,
        tqdm(
            total=n_query, desc="localize", unit="frame", disable=True if args.no_progress else None
        ) as bar,
    ):
        writer = csv.writer(file)
        writer.writerow(
            ["query", "match", "length", "confidence", "score"]
            + ([] if truth is None else ["correct"])
        )
        for first in range(0, n_query, _STREAM_BLOCK):
            stop = min(first + _STREAM_BLOCK, n_query)
            began = time.perf_counter()
            block = np.asarray(query[first:stop], dtype=np.float32)
            check_finite(block, "the query traverse", row_offset=first)  # rows of the traverse
            result = localizer.localize(
                block, windows[first:stop], reset=first == 0, progress=False
            )
            elapsed += time.perf_counter() - began
            columns = [
                range(first, stop),
                result.reference.tolist(),
                result.length.tolist(),
                [f"{value:.9g}" for value in result.confidence.tolist()],
                [f"{value:.9g}" for value in result.score.tolist()],
            ]
            if truth is not None:
                correct = np.asarray(truth[np.arange(first, stop), result.reference]).ravel()
                hits.append(correct)
                columns.append(correct.astype(int).tolist())
            writer.writerows(zip(*columns))
            lengths.append(result.length)
            bar.update(stop - first)
    return lengths, hits, elapsed


def _run_localize(args):
    # A traverse that fails part way (a frame holding NaN, an interruption) leaves nothing
    # behind, so that the same --out can be given again.
    with _Output(args.out, "localize") as out:
        query, reference = _descriptors(args, "query"), _descriptors(args, "reference")
        if query is None or reference is None:
            raise CommandError(
                "localize needs the query and reference traverses: --query/--reference files "
                "or --query-images/--reference-images folders"
            )
        localizer = _localizer(args, reference)
        windows = _prior_windows(args, len(query), len(reference))
        truth = _optional_ground_truth(args, len(query), len(reference))
        n_query = len(query)
        lengths, hits, elapsed = _stream(args, localizer, query, windows, truth, out)
    recall = (
        f"Recall@1 {np.concatenate(hits).mean():.3f}" if hits else "Recall@1 n/a (no ground truth)"
    )
    median = np.median(np.concatenate(lengths)) if lengths else float("nan")
    print(
        f"{n_query} frames: {recall}, median length {median:g}, "
        f"{n_query / max(elapsed, 1e-9):,.0f} frames/s"
    )
    print(f"wrote matches.csv to {out}/")
    return 0


COMMANDS = {
    "demo": _run_demo,
    "evaluate": _run_evaluate,
    "sweep": _run_sweep,
    "localize": _run_localize,
}


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"skvprseq: warning: {message}", file=sys.stderr)


def main(argv=None):
    """Entry point of the ``skvprseq`` command; returns the exit status.

    Input problems end in one line on stderr and exit status 1; set the environment variable
    ``SKVPRSEQ_DEBUG=1`` to see the full traceback instead.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _one_line_warning
        try:
            return COMMANDS[args.command](args)
        except KeyboardInterrupt:
            print(f"skvprseq {args.command}: interrupted; nothing written", file=sys.stderr)
            return 130
        except MemoryError:
            if os.environ.get("SKVPRSEQ_DEBUG"):
                raise
            print(
                f"skvprseq {args.command}: error: out of memory; try smaller inputs, fewer "
                "lengths or a smaller --chunk-size",
                file=sys.stderr,
            )
            return 1
        except (CommandError, ValueError, TypeError, KeyError, OSError, ImportError) as error:
            if os.environ.get("SKVPRSEQ_DEBUG"):
                raise
            message = error.args[0] if isinstance(error, KeyError) and error.args else error
            print(f"skvprseq {args.command}: error: {message}", file=sys.stderr)
            return 1


if __name__ == "__main__":
    sys.exit(main())
