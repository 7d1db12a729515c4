"""The estimators: appearance variation, AMI feature selection, the neural regressor, the
selectors of the sequence length (the paper's modulator, the fixed length, the query-adaptive
length), and their persistence.

The regressor's module needs torch and skorch; it loads on first use of one of its names
(or of :func:`paper_pipeline`), so importing this package does not import torch.
"""

import importlib

from ._adaptive import QueryAdaptiveLength
from ._ami import AMIFeatureSelector, feature_ami_scores
from ._modulation import FixedSeqLength, SeqLengthModulator, paper_pipeline
from ._persistence import load_length_rule, save_length_rule
from ._variation import AppearanceVariation

_NEURAL = ("LeakyReLUMSELoss", "SeqLengthMLP", "SeqLengthRegressor")

__all__ = [
    "AMIFeatureSelector",
    "AppearanceVariation",
    "FixedSeqLength",
    "LeakyReLUMSELoss",
    "QueryAdaptiveLength",
    "SeqLengthMLP",
    "SeqLengthModulator",
    "SeqLengthRegressor",
    "feature_ami_scores",
    "load_length_rule",
    "paper_pipeline",
    "save_length_rule",
]


def __getattr__(name):
    if name in _NEURAL:
        return getattr(importlib.import_module("._neural", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_NEURAL])
