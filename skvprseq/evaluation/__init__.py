"""Evaluation: Sects % and its scorers, splits that respect the route, the paper's protocol
(orchestration) and its report (presentation)."""

from ._metrics import (
    most_sects_then_shortest,
    neg_median_length_scorer,
    operating_margin_score,
    operating_margin_scorer,
    sects_score,
    sects_scorer,
)
from ._protocol import paper_protocol, protocol_from_sweep, transfer_protocol
from ._report import ProtocolReport, ReportRow
from ._splits import BlockedKFold, chunk_gap, paper_split

__all__ = [
    "BlockedKFold",
    "ProtocolReport",
    "ReportRow",
    "chunk_gap",
    "most_sects_then_shortest",
    "neg_median_length_scorer",
    "operating_margin_score",
    "operating_margin_scorer",
    "paper_protocol",
    "paper_split",
    "protocol_from_sweep",
    "sects_score",
    "sects_scorer",
    "transfer_protocol",
]
