"""What each command does: read its inputs, call the public API, write and print the results."""

import csv
import json
import time
from contextlib import contextmanager

import numpy as np

from ..evaluation._chunk_sizing import DEFAULT_CHUNK_SIZE, DEFAULT_STEP
from ..evaluation._methods import ADAPTIVE
from . import _inputs
from ._benchmark import dask_client, run_benchmark
from ._descriptors import descriptor_name
from ._errors import CommandError
from ._hints import ground_truth_hint, rate_hint
from ._models import MODELS_FOLDER, check_savable, localize_command, save_models
from ._options import PROTOCOL
from ._output import OutputFolder

FIGURES = {
    "recall_sweep.png": "recall vs sequence length per chunk (paper Fig. 2a)",
    "required_lengths.png": "required length per chunk (paper Fig. 2b)",
    "ami_scores.png": "AMI score per feature and the threshold (paper Fig. 3a)",
    "operating_curve.png": "Sects % of fixed lengths, with every method (RobotCar-Dusk figure)",
    "length_profile.png": "predicted length along the test route (paper Fig. 1)",
    "length_profile_adaptive.png": f"per-query lengths of {ADAPTIVE} along the test route",
}
DEFAULT_METRIC = "cosine"
DEFAULT_EXCLUSION = 2


def _progress(args):
    return False if args.no_progress else None


def _matching(args):
    """``velocities``, ``speed_range`` and ``enhance`` of the command line: the protocol's
    commands choose ("auto") unless told, the others match straight sequences without
    enhancement; a speed range replaces the velocities."""
    chooses = args.command in PROTOCOL
    for option in ("velocities", "enhance"):
        if getattr(args, option) == "auto" and not chooses:
            raise CommandError(
                f"--{option} auto chooses on the calibration part of demo and evaluate; "
                f"{args.command} takes a value"
            )
    enhance = args.enhance or ("auto" if chooses else "none")
    enhance = None if enhance == "none" else enhance
    if args.speed_range is not None:
        if args.velocities is not None:
            raise CommandError(
                "give --velocities or --speed-range, not both: --speed-range LO,HI chooses the "
                "velocities of every length"
            )
        velocities = "auto" if chooses else None
        return {"velocities": velocities, "speed_range": args.speed_range, "enhance": enhance}
    velocities = args.velocities or ("auto" if chooses else (1.0,))
    return {"velocities": velocities, "speed_range": None, "enhance": enhance}


def _sweep_options(args):
    """The options of the sweep that demo, evaluate and sweep share."""
    if args.index is not None and args.candidates is None:
        raise CommandError(
            "--index chooses how --candidates finds its matches: give --candidates K"
        )
    search = {} if args.candidates is None else {"candidates": args.candidates}
    if args.index is not None:
        search["index"] = args.index
    return {
        "lengths": args.lengths,
        "metric": args.metric or DEFAULT_METRIC,
        "alignment": args.alignment,
        "n_jobs": args.n_jobs,
        "progress": _progress(args),
        **_matching(args),
        **search,
    }


def _protocol(
    args,
    query,
    reference,
    ground_truth,
    *,
    target_recall,
    similarity=None,
    name="",
    windows="linear",
    xy=None,
):
    """The paper's protocol with the command line's options."""
    from .. import evaluation  # scikit-learn loads here, not for --help

    options = {} if not args.no_tune else {"param_grid": None}
    if windows == "positions":
        options.update(query_xy=xy[0], reference_xy=xy[1])
    if args.chunk_size is None and args.step is None:
        from ..evaluation._chunk_sizing import short_route_chunks

        n_query = len(query) if query is not None else len(similarity)
        size, step, why = short_route_chunks(n_query)
        if why is not None:
            print(
                f"chunks: {size} frames every {step}, chosen for a short route (--chunk-size "
                "and --step choose); the report's notes say why"
            )
    return evaluation.paper_protocol(
        query,
        reference,
        ground_truth,
        target_recall=target_recall,
        chunk_size=args.chunk_size,
        step=args.step,
        ref_scale=args.ref_scale,
        windows=windows,
        similarity=similarity,
        ablation=not args.no_ablation,
        coverage=args.coverage,
        confidence_level=args.confidence,
        random_state=args.seed,
        name=name,
        **_sweep_options(args),
        **options,
    )


def _route(args, *, need_reference):
    """The traverses of evaluate and sweep, their positions, the ground truth and where the
    windows are, thinned first with --resample."""
    query, reference, similarity, n_query, n_reference = _inputs.traverses(
        args, need_reference=need_reference
    )
    xy = _inputs.positions(args, n_query, n_reference)
    kept = _inputs.resampled(args, xy, n_query, n_reference)
    truth = _inputs.ground_truth(
        args, n_query, n_reference, None if xy is None else _inputs.thin(kept, *xy), kept
    )
    if kept is not None:
        query, reference = _inputs.thin(kept, query, reference)
        xy = _inputs.thin(kept, *xy)
        if similarity is not None:
            similarity = similarity[kept[0]][:, kept[1]]
        print(
            f"resampled every {args.resample:g}: {len(kept[0])} of {n_query} query and "
            f"{len(kept[1])} of {n_reference} reference frames kept"
        )
    _inputs.check_window_fits(
        args, *(similarity.shape if similarity is not None else (len(query), len(reference)))
    )
    windows = _inputs.windows_kind(args, xy)
    counts = similarity.shape if similarity is not None else (len(query), len(reference))
    hint = rate_hint(args, *counts, windows)
    if hint is not None:
        print(hint)
    return {
        "query": query,
        "reference": reference,
        "ground_truth": truth,
        "similarity": similarity,
        "windows": windows,
        "xy": xy,
    }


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
    from .. import plotting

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
        # The command line's model is always the paper's pipeline, which selects features.
        displays["ami_scores.png"] = plotting.AMIScoresDisplay.from_estimator(report.model)
        displays["operating_curve.png"] = plotting.OperatingCurveDisplay.from_report(report)
        displays["length_profile.png"] = plotting.LengthProfileDisplay.from_report(report)
        if ADAPTIVE in report.test_lengths:
            displays["length_profile_adaptive.png"] = plotting.LengthProfileDisplay.from_report(
                report, method=ADAPTIVE
            )
    for name, display in displays.items():
        display.figure_.savefig(out / name, dpi=150, bbox_inches="tight")
        plt.close(display.figure_)
    return list(displays)


def _report_to_folder(args, inputs):
    """Run the protocol on ``inputs()`` in a claimed output folder and write its report.

    ``inputs`` returns the keyword arguments of :func:`_protocol` besides ``args``; it is
    called once the folder is claimed, so that an unusable ``--out`` fails before any work.
    With ``--save-models``, the models go to ``models/`` inside the folder, and with it if
    the command fails.
    """
    saving = getattr(args, "save_models", False)
    with OutputFolder(args.out, args.command) as out:
        given = inputs()
        if saving:
            check_savable(args, len(given["reference"]))
        report = _protocol(args, **given)
        report.to_json(out / "report.json")
        (out / "report.md").write_text(report.to_markdown(), encoding="utf-8")
        _save_sweep(out, report.sweep)
        written = ["report.json", "report.md", "sweep.npz"]
        written += _figures(out, report.sweep, report.target_recall, report)
        if saving:
            saved = save_models(report, given["reference"], out / MODELS_FOLDER)
            written.append(f"{MODELS_FOLDER}/")
    print(report)
    hint = (
        None
        if args.command == "demo"
        else ground_truth_hint(args, report.sweep, given["ground_truth"], report.target_recall)
    )
    if hint is not None:
        print(f"\n{hint}")
    print(f"\nwrote {', '.join(written)} to {out}/")
    if saving:
        _print_models(args, report, saved)
    return 0


def _print_models(args, report, saved):
    """The saved models, and last the localize line of the one the report recommends."""
    from ..evaluation._report import how_it_fared, recommend, test_frames, test_part_recall

    print(
        f"\nModels for skvprseq localize --model, calibrated with {report.matching['alignment']}"
        " sequences:"
    )
    for method, path in saved.items():
        print(f"  {method}: {path}")
    if report.coverage is None:
        print(
            "(--coverage C also calibrates the rules to meet the target in a share C of the "
            "chunks, for a promise rather than the best trade-off)"
        )
    method, reason = recommend(report, list(saved))
    line, note = localize_command(args, saved[method], report)
    start, stop = test_frames(report)
    recall = test_part_recall(report, method)
    print(f"Recommended: {method}, because {reason}.")
    print(f"On the test part, which the choice did not see: {how_it_fared(report, method)}.")
    print(
        f"Its Recall@1 on the test part (query frames {start}:{stop}) was {recall:.3f}. "
        "To localize with it:"
    )
    if note is not None:
        print(f"(note: {note})")
    print(f"  {line}")


def run_demo(args):
    from ..datasets import make_traverse_pair

    if args.chunk_size is None and args.step is None:
        from ..evaluation._chunk_sizing import short_route_chunks

        try:
            short_route_chunks(args.frames)
        except ValueError as error:
            raise CommandError(
                f"--frames {args.frames}: {error}: give more --frames (the default is 6000)"
            ) from None
    elif args.frames < (args.chunk_size or DEFAULT_CHUNK_SIZE):
        raise CommandError(
            f"--frames {args.frames} is too few for windows of --chunk-size "
            f"{args.chunk_size or DEFAULT_CHUNK_SIZE} "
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
    return _report_to_folder(
        args,
        lambda: {
            "query": pair.query,
            "reference": pair.reference,
            "ground_truth": pair.ground_truth,
            "target_recall": target_recall,
            "name": f"synthetic pair ({args.difficulty})",
        },
    )


def run_evaluate(args):
    if args.save_models and args.similarity is not None:
        raise CommandError(
            "--save-models needs the descriptors the models will localize with: a model "
            "calibrated on a precomputed --similarity cannot match new frames; give --query "
            "and --reference instead"
        )

    def inputs():
        route = _route(args, need_reference=True)
        return {**route, "target_recall": args.target_recall, "name": descriptor_name(args)}

    return _report_to_folder(args, inputs)


def _print_sweep(sweep, target_recall, metrics, described=""):
    print(
        f"{len(sweep.recall)} chunks of {sweep.chunks.query_size} frames"
        + (f"; {described}" if described else "")
    )
    header = "length  mean Recall@1  median"
    if target_recall is not None:
        header += f"  % chunks >= {target_recall:g}"
    print(header)
    for column, length in enumerate(sweep.lengths):
        values = sweep.recall[:, column]
        line = f"{length:6d}  {values.mean():13.3f}  {np.median(values):6.3f}"
        if target_recall is not None:
            line += f"  {100 * (values >= target_recall).mean():16.1f}"
        print(line)
    if target_recall is not None:
        required = sweep.required_lengths(target_recall)
        reaches = (sweep.recall >= target_recall).any(axis=1)
        # A chunk that never reaches the target needs no length: it is not in the median.
        median = (
            f"median required length {np.median(required[reaches]):g} over the "
            f"{int(reaches.sum())} that do"
            if reaches.any()
            else "no required length"
        )
        print(
            f"\n{100 * reaches.mean():.1f} % of chunks reach {target_recall:g} at some length, "
            f"{100 * (1 - reaches.mean()):.1f} % never do; {median}"
        )
    print(f"\n{metrics.describe()}")
    print("\n".join(metrics.table()))


def _precision_recall_figure(out, metrics):
    """The precision-recall curves of the sweep; nothing without matplotlib (_figures said)."""
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    from ..plotting import LengthPrecisionRecallDisplay

    display = LengthPrecisionRecallDisplay.from_predictions(
        metrics.correct, metrics.confidence, lengths=metrics.lengths
    )
    display.figure_.savefig(out / "precision_recall.png", dpi=150, bbox_inches="tight")
    plt.close(display.figure_)
    return ["precision_recall.png"]


@contextmanager
def _sweep_client(args):
    """The Dask client of ``sweep --workers/--scheduler`` (a candidate search's blocks fan
    out over it), or None: the sweep runs in this process."""
    if args.workers is None and args.scheduler is None:
        yield None
        return
    if args.candidates is None:
        raise CommandError(
            "--workers and --scheduler fan out the blocks of a candidate search: give "
            "--candidates K"
        )
    with dask_client(args, n_pairs=args.workers or 1) as client:
        yield client


def run_sweep(args):
    from ..engine import sequence_sweep
    from ..engine._chunks import chunks_by
    from ..evaluation import vpr_metrics

    with OutputFolder(args.out, args.command) as out:
        route = _route(args, need_reference=False)
        similarity = route["similarity"]
        n_query, n_reference = (
            similarity.shape
            if similarity is not None
            else (len(route["query"]), len(route["reference"]))
        )
        xy = route["xy"] if route["windows"] == "positions" else (None, None)
        chunks = chunks_by(
            route["windows"],
            n_query,
            n_reference,
            route["ground_truth"],
            *xy,
            size=args.chunk_size or DEFAULT_CHUNK_SIZE,
            step=args.step or DEFAULT_STEP,
            ref_scale=args.ref_scale,
        )
        options = _sweep_options(args)
        with _sweep_client(args) as client:
            sweep = sequence_sweep(
                route["query"],
                route["reference"],
                route["ground_truth"],
                chunks,
                similarity=similarity,
                per_query=True,
                client=client,
                **options,
            )
        _save_sweep(out, sweep)
        metrics = vpr_metrics(sweep)
        record = metrics.to_dict()
        if descriptor_name(args):
            record["descriptor"] = descriptor_name(args)
        (out / "vpr_metrics.json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
        written = ["sweep.npz", "vpr_metrics.json", *_figures(out, sweep, args.target_recall)]
        written += _precision_recall_figure(out, metrics)
    _print_sweep(sweep, args.target_recall, metrics, descriptor_name(args))
    hint = ground_truth_hint(args, sweep, route["ground_truth"], args.target_recall)
    if hint is not None:
        print(f"\n{hint}")
    print(f"\nwrote {', '.join(written)} to {out}/")
    return 0


def _localizer(args, reference, n_query):
    """The localizer of ``--length`` or ``--model``, and for a model, a line saying what it
    is and how it was calibrated (None for a fixed length)."""
    from ..online import OnlineLocalizer

    if (args.model is None) == (args.length is None):
        raise CommandError("give --model DIR (a saved localizer or modulator) or --length L")
    settings = {
        "metric": args.metric or DEFAULT_METRIC,
        "exclusion": DEFAULT_EXCLUSION if args.exclusion is None else args.exclusion,
        "ref_scale": args.ref_scale,
        **_matching(args),
    }
    if args.length is not None:
        # Its history holds a sequence's frames: a length beyond the traverse only costs memory.
        if args.length > n_query:
            raise CommandError(
                f"--length {args.length} is longer than the query traverse ({n_query} frames)"
            )
        return OnlineLocalizer(reference, length=args.length, **settings), None
    return _saved_localizer(args, reference, settings)


def _not_a_model(folder):
    """The error for a --model folder that holds no save, naming the saves inside it."""
    inside = sorted(
        manifest.parent
        for pattern in ("*/localizer.json", f"{MODELS_FOLDER}/*/localizer.json")
        for manifest in folder.glob(pattern)
    )
    if inside:
        listed = ", ".join(str(path) for path in inside)
        return CommandError(f"--model {folder} holds saved models, not one: give one of {listed}")
    return CommandError(
        f"--model {folder} is not a folder from save_localizer or save_length_rule (evaluate "
        f"--save-models writes them in its output folder's {MODELS_FOLDER}/)"
    )


def _calibration_line(folder, selector, alignment):
    what = "a fixed length" if selector is None else type(selector).__name__
    if alignment is None:
        calibrated = "its calibration's sequence alignment is not recorded in the save"
    elif alignment == "trailing":
        calibrated = "calibrated with trailing sequences, as localize matches them"
    else:
        calibrated = (
            f"calibrated with {alignment} sequences, which look at future frames: online its "
            "lengths may fall short; calibrate with evaluate --alignment trailing to deploy"
        )
    return f"model {folder} ({what}): {calibrated}"


def _modulator_localizer(args, reference, settings):
    """The localizer of a save_length_rule folder, with the command line's settings."""
    from ..model import load_length_rule
    from ..online import OnlineLocalizer

    try:
        selector = load_length_rule(args.model)
    except FileNotFoundError:
        raise _not_a_model(args.model) from None
    # A modulator reads the windows' reference frames: their features must be its own.
    expected = getattr(getattr(selector, "estimator_", None), "n_features_in_", None)
    if expected is not None and expected != reference.shape[1]:
        raise CommandError(
            f"the reference has {reference.shape[1]} features but the model in {args.model} "
            f"was fitted on {expected}"
        )
    localizer = OnlineLocalizer(reference, selector=selector, lengths=selector.lengths_, **settings)
    return localizer, _calibration_line(args.model, selector, None)


def _saved_localizer(args, reference, settings):
    from ..online import load_localizer
    from ..online._persistence import saved_alignment

    try:
        localizer = load_localizer(args.model, reference)
    except FileNotFoundError:
        return _modulator_localizer(args, reference, settings)
    # Options given on the command line must agree with what the localizer was saved with.
    given = {
        "metric": args.metric,
        "exclusion": args.exclusion,
        "velocities": args.velocities,
        "speed-range": args.speed_range,
        "enhance": {"none": None}.get(args.enhance, args.enhance),
        "ref-scale": args.ref_scale if args.ref_scale != 1 else None,
    }
    saved = {
        "metric": localizer.metric,
        "exclusion": localizer.exclusion,
        "velocities": localizer.velocities.tolist(),
        "speed-range": localizer.speed_range,
        "enhance": localizer.enhance,
        "ref-scale": localizer.ref_scale,
    }
    for option, value in given.items():
        explicit = value is not None or (option == "enhance" and args.enhance == "none")
        if explicit and value != saved[option]:
            raise CommandError(
                f"--{option} {args.enhance if option == 'enhance' else value} differs from the "
                f"saved localizer's {saved[option]!r}; leave it out"
            )
    line = _calibration_line(args.model, localizer.selector, saved_alignment(args.model))
    return localizer, line


def _positions_truth(args, xy, radius):
    from ..engine import ground_truth_from_positions

    if args.ground_truth is not None or args.tolerance is not None:
        raise CommandError(
            "give at most one ground truth: --ground-truth FILE, --tolerance T, or --radius R "
            "by the positions (with --prior-radius for the prior)"
        )
    if xy is None:
        raise CommandError("--radius needs --query-positions and --reference-positions")
    return ground_truth_from_positions(*xy, radius=radius)


def _query_frames(frames, query, windows, truth):
    """The query traverse, its windows and ground-truth rows restricted to --query-frames
    START:STOP."""
    start, stop = frames
    if stop > len(query):
        raise CommandError(
            f"--query-frames {start}:{stop} reaches beyond the query traverse ({len(query)} frames)"
        )
    if windows is not None:
        windows = windows[start:stop]
    if truth is not None:
        truth = truth[start:stop]
    return query[start:stop], windows, truth


def _with_prior(localizer, args, windows):
    """The localizer with the prior of --windows tracked or global (its settings kept), or
    as it is for windows given each step."""
    from ..online import OnlineLocalizer

    kind = args.windows
    if windows is not None or kind not in ("tracked", "global"):
        if localizer.prior is not None:
            # A save with its own prior, given windows: the windows win.
            kind = None
        else:
            return localizer
    prior = {"tracked": "track", "global": "global", None: None}[kind]
    return OnlineLocalizer(
        localizer.reference,
        length=localizer.length,
        selector=localizer.selector,
        lengths=localizer.lengths,
        metric=localizer.metric,
        exclusion=localizer.exclusion,
        velocities=localizer.velocities,
        ref_scale=localizer.ref_scale,
        enhance=localizer.enhance,
        prior=prior,
        track_window=75 if args.window is None else args.window,
    )


def _write_matches(path, result, correct):
    with path.open("w", encoding="utf-8", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(
            ["query", "match", "length", "confidence", "score"]
            + ([] if correct is None else ["correct"])
        )
        columns = [
            range(len(result.reference)),
            result.reference.tolist(),
            result.length.tolist(),
            # 9 significant digits read a float32 back exactly.
            [f"{value:.9g}" for value in result.confidence.tolist()],
            [f"{value:.9g}" for value in result.score.tolist()],
        ]
        if correct is not None:
            columns.append(correct.astype(int).tolist())
        writer.writerows(zip(*columns))


def run_localize(args):
    # A traverse that fails part way (a frame holding NaN, an interruption) leaves nothing
    # behind, so that the same --out can be given again.
    with OutputFolder(args.out, args.command) as out:
        query, reference = (
            _inputs.descriptors(args, "query"),
            _inputs.descriptors(args, "reference"),
        )
        if query is None or reference is None:
            raise CommandError(
                "localize needs the query and reference traverses: --query/--reference files "
                "or --query-images/--reference-images folders"
            )
        n_query, n_reference = len(query), len(reference)
        xy = _inputs.positions(args, n_query, n_reference)
        kept = _inputs.resampled(args, xy, n_query, n_reference)
        # --radius is the ground truth's, as in evaluate, unless it is the position prior's
        # (positions windows without --prior-radius, as before the prior had its own).
        radius_is_prior = _inputs.windows_kind(args, xy) == "positions"
        truth_radius = args.radius
        if xy is None or (radius_is_prior and args.prior_radius is None):
            truth_radius = None  # the prior's, or refused with the prior
        if truth_radius is None:
            truth = _inputs.file_or_tolerance_truth(args, n_query, n_reference, kept)
        if kept is not None:
            query, reference = _inputs.thin(kept, query, reference)
            xy = _inputs.thin(kept, *xy)
            n_query, n_reference = len(query), len(reference)
        if truth_radius is not None:
            truth = _positions_truth(args, xy, truth_radius)
        localizer, model = _localizer(args, reference, n_query)
        if args.windows is None and localizer.prior is not None:
            windows = None  # the prior the localizer was saved with
        else:
            # The windows of the whole traverse: a linear prior's are index-aligned to it.
            windows = _inputs.prior_windows(args, n_query, n_reference, xy)
            localizer = _with_prior(localizer, args, windows)
            hint = rate_hint(args, n_query, n_reference, _inputs.windows_kind(args, xy))
            if hint is not None and localizer.ref_scale == 1:
                print(hint)
        if args.query_frames is not None:
            query, windows, truth = _query_frames(args.query_frames, query, windows, truth)
            n_query = len(query)
        began = time.perf_counter()
        # The whole traverse in one call, as the Python API takes it: the localizer reads a
        # memory map a block at a time, in the file's own dtype.
        result = localizer.localize(query, windows, progress=_progress(args))
        elapsed = time.perf_counter() - began
        correct = None
        if truth is not None:
            correct = np.asarray(truth[np.arange(n_query), result.reference]).ravel()
        _write_matches(out / "matches.csv", result, correct)
    recall = "n/a (no ground truth)" if correct is None else f"{correct.mean():.3f}"
    if model is not None:
        print(model)
    frames = "" if args.query_frames is None else " (query frames {}:{})".format(*args.query_frames)
    tracked = ""
    if localizer.prior == "track":
        tracked = f", {result.tracked.mean():.1%} of frames in a tracked window"
    print(
        f"{n_query} frames{frames}: Recall@1 {recall}, median length "
        f"{np.median(result.length):g}, {n_query / max(elapsed, 1e-9):,.0f} frames/s{tracked}"
    )
    print(f"wrote matches.csv to {out}/")
    return 0


RUNS = {
    "demo": run_demo,
    "evaluate": run_evaluate,
    "sweep": run_sweep,
    "localize": run_localize,
    "benchmark": run_benchmark,
}
