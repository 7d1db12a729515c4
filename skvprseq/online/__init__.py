"""Online localization for a robot: each new query frame matched now, by a trailing sequence
inside the window of its position prior (see :func:`skvprseq.windows_from_positions`), with a
fixed, modulated or query-adaptive length; and the persistence of a localizer, without pickle.
"""

from ._localizer import OnlineLocalizer
from ._persistence import load_localizer, save_localizer
from ._results import LocalizationResult, OnlineMatch

__all__ = [
    "LocalizationResult",
    "OnlineLocalizer",
    "OnlineMatch",
    "load_localizer",
    "save_localizer",
]
