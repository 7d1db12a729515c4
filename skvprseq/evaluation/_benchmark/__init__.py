"""The paper's protocol over many traverse pairs (Table II and Fig. 4): the pairs and their
checks, their TOML file, the run (in this process or on Dask, resumable) and the table."""

from ._config import load_benchmark_config
from ._pairs import BenchmarkPair
from ._run import paper_benchmark
from ._table import BenchmarkResult, PairFailure, PairResult

__all__ = [
    "BenchmarkPair",
    "BenchmarkResult",
    "PairFailure",
    "PairResult",
    "load_benchmark_config",
    "paper_benchmark",
]
