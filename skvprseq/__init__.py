"""skvprseq: learn, per place, how long a visual place recognition sequence must be.

An implementation of Malone, Vora, Peynot and Milford, "Dynamically Modulating Visual
Place Recognition Sequence Length For Minimum Acceptable Performance Scenarios"
(IROS 2024), as scikit-learn estimators. Data flows one way: descriptors -> chunks ->
sweep -> (windows, recall table) -> estimators -> metrics and report, through the
subpackages ``engine``, ``model`` and ``evaluation``; ``plotting`` draws, ``datasets``
provides, and ``online`` localizes a robot frame by frame.

Every public name below is importable from here; each loads its subpackage on first use,
so ``import skvprseq`` is quick and imports neither scikit-learn nor torch, and the names
that need torch (the loss, the network, the regressor) load it only when used.
"""

import importlib

__version__ = "0.1.0.dev0"

# Where each public name is defined, by subpackage (relative to skvprseq).
_EXPORTS = {
    "datasets._descriptors": ("HOGDescriptor", "PatchNormalizedThumbnail"),
    "engine": (
        "Chunks",
        "SweepResult",
        "as_ground_truth",
        "ground_truth_from_positions",
        "ground_truth_from_tolerance",
        "make_chunks",
        "required_lengths",
        "sequence_sweep",
        "snap_to_grid",
    ),
    "evaluation": (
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
    ),
    "model": (
        "AMIFeatureSelector",
        "AppearanceVariation",
        "FixedSeqLength",
        "LeakyReLUMSELoss",
        "QueryAdaptiveLength",
        "SeqLengthMLP",
        "SeqLengthModulator",
        "SeqLengthRegressor",
        "feature_ami_scores",
        "load_modulator",
        "paper_pipeline",
        "save_modulator",
    ),
    "online": (
        "LocalizationResult",
        "OnlineLocalizer",
        "OnlineMatch",
        "aligned_windows",
        "load_localizer",
        "save_localizer",
        "windows_from_positions",
    ),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}
_SUBPACKAGES = ("cli", "datasets", "engine", "evaluation", "model", "online", "plotting")

__all__ = sorted(_HOME)


def __getattr__(name):
    if name in _HOME:
        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *__all__, *_SUBPACKAGES})
