"""Evaluation: Sects % and its scorers, splits that respect the route, the VPR metrics
(Recall@N, precision-recall), the paper's protocol (orchestration) and its report
(presentation)."""

from ._benchmark import (
    BenchmarkPair,
    BenchmarkResult,
    PairFailure,
    PairResult,
    load_benchmark_config,
    paper_benchmark,
)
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
from ._vpr_metrics import VPRMetrics, vpr_metrics

__all__ = [
    "BenchmarkPair",
    "BenchmarkResult",
    "BlockedKFold",
    "PairFailure",
    "PairResult",
    "ProtocolReport",
    "ReportRow",
    "VPRMetrics",
    "chunk_gap",
    "load_benchmark_config",
    "most_sects_then_shortest",
    "neg_median_length_scorer",
    "operating_margin_score",
    "operating_margin_scorer",
    "paper_benchmark",
    "paper_protocol",
    "paper_split",
    "protocol_from_sweep",
    "sects_score",
    "sects_scorer",
    "transfer_protocol",
    "vpr_metrics",
]
