"""The options of the ``skvprseq`` command, each declared once for every command that takes it.

An option names the commands it belongs to; a group gathers options under one heading of the
help. ``build_parser`` gives each command the options that name it, in the order declared
here, so that adding an option to several commands is one declaration in one place.
"""

import argparse
import math
import os
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path

from .._constraints import (
    CONFIDENCE_LEVEL,
    FRACTION,
    NON_NEGATIVE_INT,
    POSITIVE_INT,
    POSITIVE_REAL,
    TARGET_RECALL,
    StrictInterval,
)
from ..datasets._synthetic import N_FEATURES, N_FRAMES
from ..engine._grid import DEFAULT_LENGTHS
from ..engine._sequences import ALIGNMENTS
from ._descriptors import descriptor_type

# Commands that run the paper's protocol, that sweep lengths over chunks, that read the
# user's traverses, and all of them.
PROTOCOL = frozenset({"demo", "evaluate"})
SWEEPING = PROTOCOL | {"sweep"}
ROUTES = frozenset({"evaluate", "sweep", "localize"})
EVERY = SWEEPING | ROUTES
BENCHMARK = frozenset({"benchmark"})

# No traverse has 2**31 frames nor a descriptor 2**31 features: a larger count is a typo,
# and refusing it here keeps it out of numpy's index arithmetic (which would overflow).
LARGEST_COUNT = 2**31 - 1
# numpy's random seeds are 32-bit.
LARGEST_SEED = 2**32 - 1


class _OneLineErrors(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, as every other error is."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(constraint, high=None):
    """An argparse type from a parameter's constraint (:mod:`skvprseq._constraints`): the
    option refuses what the function's parameter refuses, in the same words. ``high`` caps a
    count the function leaves unbounded (see ``LARGEST_COUNT``)."""
    if high is not None:
        # Counts are closed on the left; the cap is one more closed end.
        constraint = StrictInterval(Integral, constraint.left, high, closed="both")
    kind = int if constraint.type is Integral else float

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not constraint.is_satisfied_by(value):
            raise argparse.ArgumentTypeError(f"expected {constraint}, got {text!r}")
        return value

    parse.constraint = constraint
    return parse


def _count(constraint):
    """An argparse type: a count of ``constraint``, at most ``LARGEST_COUNT``."""
    return _number(constraint, LARGEST_COUNT)


def _jobs(text):
    """An argparse type: -1 (every core) or a number of parallel jobs up to the cores."""
    cores = os.cpu_count() or 1
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not (value == -1 or 1 <= value <= cores):
        raise argparse.ArgumentTypeError(
            f"expected -1 (every core) or a number of jobs from 1 to the {cores} cores here, "
            f"got {text!r}"
        )
    return value


_positive = _number(POSITIVE_REAL)
_target_recall = _number(TARGET_RECALL)
_coverage = _number(FRACTION)
_confidence = _number(CONFIDENCE_LEVEL)
_seed = _number(NON_NEGATIVE_INT, LARGEST_SEED)


def _listed(parse, example, other=""):
    """An argparse type: comma-separated values, each read by ``parse``; ``other`` names what
    else the option takes, for the message."""

    def parse_all(text):
        try:
            return [parse(part) for part in text.split(",") if part.strip()]
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(
                f"expected {other}comma-separated values such as {example}, each "
                f"{parse.constraint}, got {text!r}"
            ) from None

    return parse_all


def _frame_range(text):
    """An argparse type: ``START:STOP``, ``0 <= START < STOP``."""
    try:
        start, stop = (int(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:STOP, two frame indices, got {text!r}"
        ) from None
    if not 0 <= start < stop:
        raise argparse.ArgumentTypeError(f"expected 0 <= START < STOP, got {text!r}")
    return start, stop


_lengths = _listed(_count(POSITIVE_INT), "1,3,5")
_each_velocity = _listed(_positive, "0.8,1,1.25", other="'auto' or ")


def _velocities(text):
    """An argparse type: "auto" or comma-separated velocities above 0."""
    if text.strip() == "auto":
        return "auto"
    return _each_velocity(text)


_radius = _count(POSITIVE_INT)


def _speed_range(text):
    """An argparse type: ``LO,HI``, two finite velocities with ``0 < LO < HI``."""
    try:
        lo, hi = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected two numbers LO,HI such as 0.6,1.6, got {text!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise argparse.ArgumentTypeError(
            f"expected finite velocities with 0 < LO < HI such as 0.6,1.6, got {text!r}"
        )
    return (lo, hi)


def _enhance(text):
    """An argparse type: "auto", "none" or a contrast radius of at least 1 frame."""
    if text.strip() in ("auto", "none"):
        return text.strip()
    try:
        return _radius(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected 'auto', 'none' or {_radius.constraint}, got {text!r}"
        ) from None


@dataclass(frozen=True)
class Option:
    """One option: its flags, the commands that take it, and its ``add_argument`` settings.

    ``help`` is plain text (a ``%`` is a percent sign) in which ``{command}`` stands for the
    command's name; ``required_by`` lists the commands for which the option is required.
    """

    flags: tuple
    commands: frozenset
    settings: dict
    required_by: frozenset = frozenset()

    def add_to(self, group, command):
        settings = dict(self.settings)
        # argparse %-formats help texts: escape the percent signs of plain text.
        settings["help"] = settings["help"].format(command=command).replace("%", "%%")
        if self.flags[0].startswith("-"):  # a positional argument is always required
            settings["required"] = command in self.required_by
        group.add_argument(*self.flags, **settings)


def option(*flags, commands, required_by=(), **settings):
    return Option(flags, frozenset(commands), settings, frozenset(required_by))


@dataclass(frozen=True)
class Group:
    """A heading of the help and the options under it."""

    title: str
    description: str | None
    options: tuple


GROUPS = (
    Group(
        "benchmark",
        "the pairs, and where they run",
        (
            option(
                "config",
                commands=BENCHMARK,
                type=Path,
                metavar="CONFIG.toml",
                help="the traverse pairs: a TOML file of [[pairs]] tables and optional "
                "[defaults] (see the user guide's benchmark page)",
            ),
            option(
                "--resume",
                commands=BENCHMARK,
                action="store_true",
                help="continue the run whose --out folder is given: the pairs it finished "
                "(unchanged in the file) are kept, the others run",
            ),
            option(
                "--workers",
                commands=BENCHMARK | {"sweep"},
                type=_number(NON_NEGATIVE_INT, 4096),
                metavar="N",
                help="Dask worker processes of a local cluster, one thread each (benchmark's "
                "default: one per core, at most one per pair); 0 runs the pairs one after "
                "another in this process; sweep with --candidates: fan its blocks of query "
                "frames out over N workers, which memory-map the .npy descriptor files "
                "(default: in this process)",
            ),
            option(
                "--scheduler",
                commands=BENCHMARK | {"sweep"},
                metavar="ADDRESS",
                help="run on an existing Dask cluster, e.g. tcp://host:8786, instead of a "
                "local one (its workers must read the files at the paths given)",
            ),
        ),
    ),
    Group(
        "synthetic pair",
        None,
        (
            option(
                "--frames",
                commands={"demo"},
                type=_count(N_FRAMES),
                default=6000,
                metavar="N",
                help="frames per traverse (default: 6000)",
            ),
            option(
                "--features",
                commands={"demo"},
                type=_count(N_FEATURES),
                default=1024,
                metavar="N",
                help="descriptor size, at least 64 (default: 1024)",
            ),
            option(
                "--difficulty",
                commands={"demo"},
                choices=["easy", "medium", "hard"],
                default="medium",
                help="query conditions (default: medium)",
            ),
            option(
                "--pair-seed",
                commands={"demo"},
                type=_seed,
                default=0,
                metavar="S",
                help="random seed of the pair (default: 0)",
            ),
        ),
    ),
    Group(
        "traverses",
        "descriptor files (.npy, .npz, .mat, .h5) or folders of images, in route order",
        (
            option("--query", commands=ROUTES, type=Path, metavar="FILE", help="query descriptors"),
            option(
                "--reference",
                commands=ROUTES,
                type=Path,
                metavar="FILE",
                help="reference descriptors",
            ),
            option(
                "--query-key",
                commands=ROUTES,
                metavar="KEY",
                help="array name in a .npz/.mat/.h5 query file",
            ),
            option(
                "--reference-key",
                commands=ROUTES,
                metavar="KEY",
                help="array name in a .npz/.mat/.h5 reference file",
            ),
            option(
                "--query-images",
                commands=ROUTES,
                type=Path,
                metavar="DIR",
                help="folder of query images (described as --descriptor says)",
            ),
            option(
                "--reference-images",
                commands=ROUTES,
                type=Path,
                metavar="DIR",
                help="folder of reference images",
            ),
            option(
                "--descriptor",
                commands=ROUTES,
                type=descriptor_type,
                metavar="SPEC",
                help="how the images are described: thumbnail[:size=HxW,patch=P] (patch-"
                "normalized thumbnails, the default: size=32x64,patch=4), raw (the pixels as "
                "they are, for frames already small) or hog[:size=HxW,cell=C,block=B,"
                "orientations=N] (HOGDescriptor); the feature count is printed",
            ),
            option(
                "--cache",
                commands=ROUTES,
                type=Path,
                metavar="DIR",
                help="folder of the descriptor cache: a second run on the same image folders "
                "with the same --descriptor reads the descriptors from it (default: "
                "skvprseq-cache beside the --out folder)",
            ),
            option(
                "--similarity",
                commands={"evaluate", "sweep"},
                type=Path,
                metavar="FILE",
                help="precomputed (n_query, n_reference) similarity matrix, higher = better; "
                "evaluate still needs --reference or --reference-images: the model reads them",
            ),
            option(
                "--similarity-key",
                commands={"evaluate", "sweep"},
                metavar="KEY",
                help="array name in the similarity file",
            ),
        ),
    ),
    Group(
        "ground truth",
        "evaluate and sweep need one: a file, a frame tolerance, or position files with "
        "--radius; localize may take a file or a tolerance, for Recall@1 and the correct column",
        (
            option(
                "--ground-truth",
                commands=ROUTES,
                type=Path,
                metavar="FILE",
                help="(query, reference) pairs, a boolean matrix or the VPR-Bench (n, 2) object "
                "array (.npy, .npz, .mat, .csv)",
            ),
            option(
                "--ground-truth-key",
                commands=ROUTES,
                metavar="KEY",
                help="array name in the ground-truth file",
            ),
            option(
                "--allow-pickle",
                commands=ROUTES,
                action="store_true",
                help="allow a pickled ground-truth file (the VPR-Bench object array); loading "
                "a pickle runs code: only for files you trust",
            ),
            option(
                "--tolerance",
                commands=ROUTES,
                type=_count(NON_NEGATIVE_INT),
                metavar="T",
                help="index-aligned traverses: query i matches references |i - j| <= T",
            ),
        ),
    ),
    Group(
        "positions",
        "x, y of every frame (CSV, e.g. GPS), with --radius: the ground truth of evaluate and "
        "sweep, the prior window of each query for localize",
        (
            option(
                "--query-positions",
                commands=ROUTES,
                type=Path,
                metavar="CSV",
                help="query x, y per frame",
            ),
            option(
                "--reference-positions",
                commands=ROUTES,
                type=Path,
                metavar="CSV",
                help="reference x, y per frame",
            ),
            option(
                "--radius",
                commands=ROUTES,
                type=_positive,
                metavar="R",
                help="distance, in the unit of the positions: a reference frame within R of a "
                "query is a correct match (evaluate, sweep); a query's window is the run of "
                "consecutive reference frames within R around its nearest one (localize)",
            ),
            option(
                "--prior-radius",
                commands={"localize"},
                type=_positive,
                metavar="R",
                help="the position prior's radius: a query's window is the run of consecutive "
                "reference frames within R around its nearest one (--radius then is the "
                "ground truth's, as in evaluate; without --prior-radius, --radius is the "
                "prior's, as before)",
            ),
            option(
                "--outside",
                commands={"localize"},
                choices=["raise", "nearest"],
                default="raise",
                help="a query with no reference frame within R: stop with an error (raise, the "
                "default), or use the window of its nearest reference frame",
            ),
        ),
    ),
    Group(
        "windows",
        "the coarse position prior: the reference frames a query may match",
        (
            option(
                "--chunk-size",
                commands=SWEEPING,
                type=_count(POSITIVE_INT),
                metavar="M",
                help="query frames per coarse-position-prior window (default: 75; demo and "
                "evaluate choose it, with --step, on a route too short for 75 every 5, and "
                "print what they chose)",
            ),
            option(
                "--step",
                commands=SWEEPING,
                type=_count(POSITIVE_INT),
                metavar="S",
                help="frames between consecutive window starts (default: 5, as the paper's "
                "Table I; chosen with --chunk-size on a short route)",
            ),
            option(
                "--window",
                commands={"localize"},
                type=_count(POSITIVE_INT),
                metavar="M",
                help="a window of M reference frames centered on each query's index-aligned "
                "reference frame floor(i * ref_scale), shifted to stay inside the reference "
                "traverse near its ends (the paper's windows hold 75); with --windows "
                "tracked, the frames of the tracked window (default: 75)",
            ),
            option(
                "--query-frames",
                commands={"localize"},
                type=_frame_range,
                metavar="START:STOP",
                help="localize only the query frames START .. STOP - 1 (the test part that "
                "evaluate prints), the localizer switched on at START knowing nothing",
            ),
            option(
                "--windows",
                commands=ROUTES,
                choices=["linear", "ground-truth", "positions", "tracked", "global"],
                help="where the reference windows are: from the frame rates (linear: "
                "make_chunks with --ref-scale; for localize, --window M), where the ground "
                "truth puts the route (evaluate, sweep), where the position files put it "
                "(a GPS prior; localize also needs --prior-radius), or the robot's own "
                "prior without GPS (evaluate, localize): tracked, the windows its track "
                "searches (evaluate simulates them causally), or global, the whole reference. "
                "Default: linear, or positions for localize with position files",
            ),
            option(
                "--resample",
                commands=ROUTES,
                type=_positive,
                metavar="SPACING",
                help="first thin both traverses to one frame per SPACING of path length, by "
                "their position files (as the paper's 1 m sampling); the ground truth comes "
                "from a file (its rows and columns kept) or from the positions with --radius",
            ),
            option(
                "--ref-scale",
                commands=EVERY,
                type=_positive,
                default=1.0,
                metavar="F",
                help="reference frames per query frame, when the traverses were sampled at "
                "different rates: it scales the reference windows (default: 1.0)",
            ),
        ),
    ),
    Group(
        "sequences",
        None,
        (
            option(
                "--lengths",
                commands=SWEEPING,
                type=_lengths,
                default=list(DEFAULT_LENGTHS),
                metavar="L1,L2,...",
                help="sequence lengths to sweep, increasing; must start at 1 for demo and "
                "evaluate (default: 1,3,...,21)",
            ),
            option(
                "--alignment",
                commands=SWEEPING,
                choices=list(ALIGNMENTS),
                default="centered",
                help="centered sequences (offline evaluation, the default) or trailing ones "
                "(only past frames, as online use)",
            ),
            option(
                "--metric",
                commands=EVERY,
                choices=["cosine", "euclidean"],
                help="frame similarity of the descriptors (default: cosine; for localize with "
                "a saved localizer, its own); ignored with --similarity",
            ),
            option(
                "--velocities",
                commands=EVERY,
                type=_velocities,
                metavar="V1,V2,...",
                help="relative speeds of the reference to search, in reference frames per "
                "query frame (times --ref-scale), for traverses driven at changing speeds, "
                "e.g. 0.6,0.8,1,1.25,1.6; 'auto' (the default of demo and evaluate) chooses on "
                "the calibration chunks between 1 and that search; sweep and localize default "
                "to 1 (straight sequences)",
            ),
            option(
                "--speed-range",
                commands=EVERY,
                type=_speed_range,
                metavar="LO,HI",
                help="instead of --velocities: at each length L, every velocity e/(L-1) with e "
                "an integer from LO(L-1) to HI(L-1), every end offset the sequence tells apart "
                "(SeqSLAM's search), e.g. 0.6,1.6",
            ),
            option(
                "--enhance",
                commands=EVERY,
                type=_enhance,
                metavar="R",
                help="local contrast enhancement of radius R frames (SeqSLAM's), or 'none'; "
                "'auto' (the default of demo and evaluate) chooses on the calibration chunks "
                "between none and 10; sweep and localize default to none",
            ),
            option(
                "--candidates",
                commands=SWEEPING,
                type=_count(POSITIVE_INT),
                metavar="K",
                help="score, for each query, only the reference frames that the K best "
                "single-frame matches of its sequence's frames vote for (a candidate search, "
                "for windows of thousands of frames or more: a global search of a large map); "
                "K at least the window gives the full search's decisions (default: the full "
                "search)",
            ),
            option(
                "--index",
                commands=SWEEPING,
                choices=["exact", "faiss"],
                help="with --candidates: find the single-frame matches exactly (the default) or "
                'with an approximate faiss index (pip install "skvprseq[ann]")',
            ),
            option(
                "--exclusion",
                commands={"localize"},
                type=_count(NON_NEGATIVE_INT),
                metavar="E",
                help="candidates within E frames of the best one are not its rivals in the "
                "confidence (default: the saved localizer's, else 2)",
            ),
        ),
    ),
    Group(
        "length",
        "localize: one of a saved model or a fixed length",
        (
            option(
                "--model",
                commands={"localize"},
                type=Path,
                metavar="DIR",
                help="a folder from save_localizer (its selector and settings, e.g. "
                "models/<method> of evaluate --save-models), or from save_length_rule (a "
                "SeqLengthModulator or FixedSeqLength, with --metric and --exclusion)",
            ),
            option(
                "--length",
                commands={"localize"},
                type=_count(POSITIVE_INT),
                metavar="L",
                help="a fixed sequence length, at most the query traverse's frames",
            ),
        ),
    ),
    Group(
        "target and model",
        None,
        (
            option(
                "--target-recall",
                commands=SWEEPING,
                required_by={"evaluate"},
                type=_target_recall,
                metavar="T",
                help="target Recall@1, in (0, 1]: required by evaluate; demo uses the "
                "synthetic pair's recommended target without it; sweep draws it and labels "
                "the chunks with the length they need",
            ),
            option(
                "--seed",
                commands=PROTOCOL,
                type=_seed,
                default=0,
                metavar="S",
                help="random seed of the networks (default: 0)",
            ),
            option(
                "--no-tune",
                commands=PROTOCOL,
                action="store_true",
                help="keep the paper's loss asymmetry (gamma=0.01) instead of the protocol's "
                "gamma=0.3",
            ),
            option(
                "--no-ablation",
                commands=PROTOCOL,
                action="store_true",
                help="skip Ours without feature selection",
            ),
            option(
                "--save-models",
                commands={"evaluate"},
                action="store_true",
                help="also save every method with a length rule fitted on the calibration "
                "part (Fixed (Train Len), Ours, Adaptive (query) and, with --coverage, the "
                "calibrated ones) in the output folder's models/<method>/, each for localize "
                "--model, and print the localize command of the one the report recommends; "
                "calibrate with --alignment trailing for online use",
            ),
            option(
                "--coverage",
                commands=PROTOCOL,
                type=_coverage,
                metavar="C",
                help="also calibrate Fixed, Ours and Adaptive on the calibration chunks so that "
                "a share C of the chunks meets the target, with confidence --confidence, and "
                "report what was promised, a forward check and what the test part achieved",
            ),
            option(
                "--confidence",
                commands=PROTOCOL,
                type=_confidence,
                default=0.9,
                metavar="P",
                help="confidence level of the --coverage promise: its lower bound on the "
                "calibration chunks, a bootstrap over blocks of overlapping chunks, must reach "
                "C at this level (and every stretch of them C), in (0, 1) (default: 0.9)",
            ),
        ),
    ),
    Group(
        "output and execution",
        None,
        (
            option(
                "--out",
                commands=EVERY | BENCHMARK,
                type=Path,
                metavar="DIR",
                help="folder for the results; must not exist or be empty, except for "
                "benchmark --resume (default: a new folder skvprseq-{command}-<date-time> "
                "here)",
            ),
            option(
                "--no-progress",
                commands=EVERY | BENCHMARK,
                action="store_true",
                help="hide the progress bars (shown on a terminal)",
            ),
            option(
                "--n-jobs",
                commands=SWEEPING | BENCHMARK,
                type=_jobs,
                metavar="N",
                help="parallel threads for the sweep and fits while tuning; -1: every core "
                "(default: 1)",
            ),
            option(
                "--debug",
                commands=EVERY | BENCHMARK,
                action="store_true",
                help="on an error, show its traceback (as the environment variable "
                "SKVPRSEQ_DEBUG=1 does)",
            ),
        ),
    ),
)


@dataclass(frozen=True)
class Command:
    help: str
    description: str


COMMANDS = {
    "demo": Command(
        "the whole protocol on a built-in synthetic traverse pair",
        "Generate a synthetic traverse pair, run the paper's protocol on it (sweep, 30/20/50 "
        "split, fit, test), print the report table, and write the figures and report.json.",
    ),
    "evaluate": Command(
        "the whole protocol on your traverse pair",
        "Run the paper's protocol on your traverse pair: sweep the lengths in every window, "
        "calibrate on the first 50 % of the route (30 % train, 20 % validation), test on the "
        "rest, print the table, and write the figures and report.json.",
    ),
    "sweep": Command(
        "the sweep alone, to choose a target recall",
        "Sweep sequence lengths in every window and plot recall per chunk (Fig. 2a) and, with "
        "--target-recall, the required length per chunk (Fig. 2b).",
    ),
    "benchmark": Command(
        "the protocol on many traverse pairs: the paper's Table II",
        "Run the paper's protocol on every traverse pair of CONFIG.toml, fanned out over "
        "Dask workers, and write the table over the pairs in the layout of the paper's Table "
        "II (benchmark.md, benchmark.csv, benchmark.json), the delta bars of its Fig. 4 and "
        "each pair's report (pairs/NAME/). Finished pairs are kept as they finish: after an "
        "interruption or a failed pair, run again with --resume --out DIR.",
    ),
    "localize": Command(
        "localize a query traverse online, frame by frame",
        "Stream the query traverse through an online localizer: each frame is matched by a "
        "trailing sequence (itself and the frames before it) against the reference frames of "
        "its prior window, with the length of a saved model or a fixed length. Writes "
        "matches.csv (query, match, length, confidence, score and, with ground truth, "
        "correct) and prints Recall@1, the median length and the frames per second.",
    ),
}


def build_parser():
    """The argument parser of the ``skvprseq`` command."""
    parser = _OneLineErrors(
        prog="skvprseq",
        description="Learn, per place, how long a visual place recognition sequence must be "
        "to reach a target Recall@1 (Malone et al., IROS 2024).",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, command in COMMANDS.items():
        subparser = commands.add_parser(name, help=command.help, description=command.description)
        for group in GROUPS:
            options = [option for option in group.options if name in option.commands]
            if options:
                heading = subparser.add_argument_group(group.title, group.description)
                for declared in options:
                    declared.add_to(heading, name)
    return parser
