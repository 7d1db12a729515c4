"""The names of the protocol's methods, as its report's rows and its figures call them.

The strings are API (the Definitions page): ``report.row(OURS)`` and ``report.row("Ours")``
are the same row. Code names a method by its constant, so that a typo is a NameError, not a
row silently missing.
"""

# The paper's rows (Tables II-IV), in the table's order.
NO_SEQ = "No Seq"
OURS = "Ours"
FIXED_TRAIN_LEN = "Fixed (Train Len)"
FIXED_MATCH_LEN = "Fixed (Match Len)"
FIXED_MATCH_SECTS = "Fixed (Match Sects)"
# Per query, from the match itself (with per-query outcomes).
ADAPTIVE = "Adaptive (query)"
# Calibrated on the calibration chunks to meet the target in a share of them (coverage).
FIXED_CALIBRATED = "Fixed (calibrated)"
OURS_CALIBRATED = "Ours (calibrated)"
ADAPTIVE_CALIBRATED = "Adaptive (calibrated)"
# The ablation of Table III: Ours without its feature-selection step.
ABLATION = "Ours (no feat. sel.)"

# Each adaptive method's own operating curve, swept over its knob.
OURS_OFFSET_CURVE = "Ours (offset)"
ADAPTIVE_THRESHOLD_CURVE = "Adaptive (threshold)"
