"""skvprseq: learn, per place, how long a visual place recognition sequence must be.

An implementation of Malone, Vora, Peynot and Milford, "Dynamically Modulating Visual
Place Recognition Sequence Length For Minimum Acceptable Performance Scenarios"
(IROS 2024), as scikit-learn estimators. Data flows one way: descriptors -> chunks ->
sweep -> (windows, recall table) -> estimators -> metrics and report, through the
subpackages ``engine``, ``model`` and ``evaluation``; ``plotting`` draws and ``datasets``
provides. The names that need torch load it on first use.
"""

from .datasets._descriptors import HOGDescriptor, PatchNormalizedThumbnail
from .engine import (
    Chunks,
    SweepResult,
    as_ground_truth,
    ground_truth_from_positions,
    ground_truth_from_tolerance,
    make_chunks,
    required_lengths,
    sequence_sweep,
    snap_to_grid,
)
from .evaluation import (
    BlockedKFold,
    ProtocolReport,
    ReportRow,
    chunk_gap,
    most_sects_then_shortest,
    neg_median_length_scorer,
    operating_margin_score,
    operating_margin_scorer,
    paper_protocol,
    paper_split,
    protocol_from_sweep,
    sects_score,
    sects_scorer,
    transfer_protocol,
)
from .model import (
    AMIFeatureSelector,
    AppearanceVariation,
    FixedSeqLength,
    SeqLengthModulator,
    feature_ami_scores,
    load_modulator,
    paper_pipeline,
    save_modulator,
)

__version__ = "0.1.0.dev0"

# Defined in skvprseq.model._neural, which imports torch: loaded on first access.
_NEURAL = ("LeakyReLUMSELoss", "SeqLengthMLP", "SeqLengthRegressor")

__all__ = [
    "AMIFeatureSelector",
    "AppearanceVariation",
    "BlockedKFold",
    "Chunks",
    "FixedSeqLength",
    "HOGDescriptor",
    "LeakyReLUMSELoss",
    "PatchNormalizedThumbnail",
    "ProtocolReport",
    "ReportRow",
    "SeqLengthMLP",
    "SeqLengthModulator",
    "SeqLengthRegressor",
    "SweepResult",
    "as_ground_truth",
    "chunk_gap",
    "feature_ami_scores",
    "ground_truth_from_positions",
    "ground_truth_from_tolerance",
    "load_modulator",
    "make_chunks",
    "most_sects_then_shortest",
    "neg_median_length_scorer",
    "operating_margin_score",
    "operating_margin_scorer",
    "paper_pipeline",
    "paper_protocol",
    "paper_split",
    "protocol_from_sweep",
    "required_lengths",
    "save_modulator",
    "sects_score",
    "sects_scorer",
    "sequence_sweep",
    "snap_to_grid",
    "transfer_protocol",
]


def __getattr__(name):
    if name in _NEURAL:
        from . import model

        return getattr(model, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_NEURAL])
