"""skvprseq: learn, per place, how long a visual place recognition sequence must be.

An implementation of Malone, Vora, Peynot and Milford, "Dynamically Modulating Visual
Place Recognition Sequence Length For Minimum Acceptable Performance Scenarios"
(IROS 2024), as scikit-learn estimators. Data flows one way: descriptors -> chunks ->
sweep -> (windows, recall table) -> estimators -> metrics and report.
"""

from ._chunks import Chunks, make_chunks
from ._descriptors import HOGDescriptor, PatchNormalizedThumbnail
from ._evaluation import (
    ProtocolReport,
    ReportRow,
    paper_protocol,
    protocol_from_sweep,
    transfer_protocol,
)
from ._feature_selection import AMIFeatureSelector
from ._ground_truth import (
    as_ground_truth,
    ground_truth_from_positions,
    ground_truth_from_tolerance,
)
from ._metrics import (
    most_sects_then_shortest,
    neg_median_length_scorer,
    operating_margin_score,
    operating_margin_scorer,
    sects_score,
    sects_scorer,
)
from ._model_selection import BlockedKFold, chunk_gap, paper_split
from ._modulation import FixedSeqLength, SeqLengthModulator, paper_pipeline, snap_to_grid
from ._neural import LeakyReLUMSELoss, SeqLengthMLP, SeqLengthRegressor
from ._persistence import load_modulator, save_modulator
from ._sweep import SweepResult, required_lengths, sequence_sweep
from ._variation import AppearanceVariation

__version__ = "0.1.0.dev0"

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
