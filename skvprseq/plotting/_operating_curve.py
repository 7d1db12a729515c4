"""OperatingCurveDisplay: Sects % of every fixed length and the learned points."""

from numbers import Real

import numpy as np

from .._compat import _validate_style_kwargs
from .._constraints import LENGTHS, POSITIVE_REAL, HasAttributes, StrictInterval
from .._validation import check_lengths, check_numeric_array, check_value
from ..evaluation._methods import ABLATION, FIXED_TRAIN_LEN, OURS
from ._base import AXES, NAME, SECTS_LABEL, Display, length_ticks, validated, vector

# A Sects %: the percentage of chunks meeting the target.
_PERCENT = StrictInterval(Real, 0, 100, closed="both")


def _point(value, name):
    """An operating point ``(median_length, sects)``, as two floats."""
    point = check_numeric_array(value, name, dtype=np.float64)
    if point.shape != (2,):
        raise ValueError(f"{name} must be a pair (median_length, sects), got {value!r}")
    return (
        check_value(point[0], POSITIVE_REAL, f"{name}'s median_length"),
        check_value(point[1], _PERCENT, f"{name}'s sects"),
    )


def _promise(value):
    """A coverage promise: ``{"asked": Sects %, "label": str, "bounds": {name: point}}``."""
    if not {"asked", "bounds"} <= set(value):
        raise TypeError(
            f"promise must be a dict with 'asked' (Sects %) and 'bounds' (label to "
            f"(median_length, bound)), got {value!r}"
        )
    asked = check_value(value["asked"], _PERCENT, "promise['asked']")
    if not isinstance(value["bounds"], dict):
        raise TypeError(f"promise['bounds'] must be a dict, got {value['bounds']!r}")
    bounds = {
        str(name): _point(point, f"promise['bounds'][{name!r}]")
        for name, point in value["bounds"].items()
    }
    label = str(value.get("label", f"coverage asked: {asked:g} %"))
    return {"asked": asked, "label": label, "bounds": bounds}


def _curve(value, name):
    """A labelled curve ``(median lengths, Sects %)``, as two float arrays of one length."""
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(f"{name} must be a pair (median lengths, Sects %), got {value!r}")
    median, sects = (vector(part, name) for part in value)
    if median.shape != sects.shape:
        raise ValueError(f"{name} must pair equally many lengths and Sects %")
    if median.min() <= 0 or sects.min() < 0 or sects.max() > 100:
        raise ValueError(f"{name} must hold positive lengths and Sects % in [0, 100]")
    return median, sects


class OperatingCurveDisplay(Display):
    """Sects % of every fixed sequence length, and where the learned lengths land (the
    RobotCar-Dusk figure of the paper).

    The operating curve joins the Sects % of the fixed lengths; Ours is the point (median
    predicted length, Sects %), above the curve when it beats every fixed length no longer
    than its median: the shaded region lies above the curve's running maximum (its
    envelope, drawn dashed where a shorter length does better than a longer one). Other
    methods (the ablation, the query-adaptive length, the calibrated methods, a model
    trained on another traverse, a baseline) are extra labelled points, and an adaptive
    method's own operating curve, swept over its knob (an offset added to Ours' lengths, the
    query-adaptive threshold), is a dashed line, to compare with the fixed lengths' curve as
    a whole. With a coverage promise, a dotted line marks the Sects % asked and a hollow
    triangle under each calibrated method's point marks the lower bound of its Sects % on
    the calibration chunks (the smaller of the bootstrap bound and its worst stretch: what
    was compared with the line), what it promised. Create it with :meth:`from_report` or
    :meth:`from_predictions`; the parameters are stored as attributes.

    Parameters
    ----------
    lengths : ndarray of int, shape (n_lengths,)
        The fixed lengths of the curve.
    fixed_sects : ndarray of shape (n_lengths,)
        Sects % of each fixed length.
    ours : tuple of (float, float)
        Our ``(median_length, sects)``.
    others : dict of str to (float, float)
        More labelled ``(median_length, sects)`` points.
    curves : dict of str to (ndarray, ndarray)
        More labelled curves, as (median lengths, Sects %).
    promise : dict or None, default=None
        A coverage promise: ``asked`` (the Sects % asked), ``label`` (what the line says)
        and ``bounds`` (label to ``(median_length, lower bound)``).
    name : str or None, default=None
        Title of the axes.

    Attributes
    ----------
    curve_ : matplotlib.lines.Line2D
        The operating curve.
    ours_ : matplotlib.lines.Line2D
        Our point.
    others_ : dict of str to matplotlib.lines.Line2D
        The other points.
    curves_ : dict of str to matplotlib.lines.Line2D
        The other curves.
    promise_ : matplotlib.lines.Line2D or None
        The line of the Sects % asked.
    bounds_ : dict of str to matplotlib.lines.Line2D
        The calibration bounds of the calibrated methods.
    fill_ : matplotlib.collections.PolyCollection or None
        The region above the envelope of the curve, when shaded.
    envelope_ : matplotlib.lines.Line2D or None
        The envelope (running maximum) of the curve, where it differs from the curve.
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> from skvprseq.plotting import OperatingCurveDisplay
    >>> display = OperatingCurveDisplay.from_predictions(
    ...     [1, 3, 5, 7], [20.0, 45.0, 60.0, 70.0], ours=(4, 66.0),
    ...     others={"Ours (no feat. sel.)": (5, 58.0)})
    >>> display.ours_.get_xydata().tolist()
    [[4.0, 66.0]]
    """

    def __init__(
        self, *, lengths, fixed_sects, ours, others=None, curves=None, promise=None, name=None
    ):
        self.lengths = lengths
        self.fixed_sects = fixed_sects
        self.ours = ours
        self.others = others
        self.curves = curves
        self.promise = promise
        self.name = name

    @validated({"ax": AXES, "shade": ["boolean"]})
    def plot(self, ax=None, *, shade=True, **kwargs):
        """Draw the operating curve and the points.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        shade : bool, default=True
            Shade the region above the envelope of the curve, where a point beats every
            fixed length no longer than it.
        **kwargs
            Passed to :meth:`matplotlib.axes.Axes.plot` for the curve.

        Returns
        -------
        display : OperatingCurveDisplay
        """
        # Wider than the default, for the legend beside the axes.
        ax = self._axes(ax, figsize=(9, 4.8))
        style = _validate_style_kwargs(
            {"color": "tab:blue", "marker": "o", "label": "fixed lengths (operating curve)"}, kwargs
        )
        (self.curve_,) = ax.plot(self.lengths, self.fixed_sects, **style)
        # The margins are taken against the best fixed length no longer: the running maximum.
        envelope = np.maximum.accumulate(np.asarray(self.fixed_sects, dtype=np.float64))
        self.envelope_ = None
        if not np.array_equal(envelope, self.fixed_sects):
            (self.envelope_,) = ax.plot(
                self.lengths,
                envelope,
                color=self.curve_.get_color(),
                linestyle="--",
                linewidth=1,
                label="best fixed length no longer (envelope)",
            )
        self.fill_ = None
        if shade:
            self.fill_ = ax.fill_between(
                self.lengths,
                envelope,
                100,
                color=self.curve_.get_color(),
                alpha=0.08,
                linewidth=0,
                label="above the operating curve",
            )
        median, sects = self.ours
        (self.ours_,) = ax.plot(
            [median],
            [sects],
            linestyle="none",
            marker="*",
            markersize=16,
            color="tab:red",
            markeredgecolor="black",
            zorder=5,
            label=f"{OURS} ({sects:.1f} % at length {median:g})",
        )
        markers = "sD^vPX<>"
        colors = ["tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive"]
        self.curves_ = {}
        for i, (name, (median, sects)) in enumerate((self.curves or {}).items()):
            (self.curves_[name],) = ax.plot(
                median,
                sects,
                linestyle="--",
                marker=".",
                linewidth=1.2,
                color=colors[-1 - i % len(colors)],
                zorder=3,
                label=f"{name}, swept",
            )
        self.others_ = {}
        for i, (name, (median, sects)) in enumerate((self.others or {}).items()):
            (self.others_[name],) = ax.plot(
                [median],
                [sects],
                linestyle="none",
                marker=markers[i % len(markers)],
                markersize=9,
                color=colors[i % len(colors)],
                markeredgecolor="black",
                zorder=4,
                label=f"{name} ({sects:.1f} % at length {median:g})",
            )
        self._plot_promise(ax, markers, colors)
        ax.set(
            xlabel="sequence length (frames; the median for learned lengths)", ylabel=SECTS_LABEL
        )
        length_ticks(ax.xaxis, self.lengths)
        ax.set_ylim(top=102)
        # Points may fall anywhere, above or below the curve: keep the legend off the axes.
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0, fontsize="small")
        return self._finish(ax)

    def _plot_promise(self, ax, markers, colors):
        """The Sects % asked, and each calibrated method's bound in its point's colour."""
        self.promise_, self.bounds_ = None, {}
        if self.promise is None:
            return
        self.promise_ = ax.axhline(
            self.promise["asked"],
            color="0.3",
            linestyle=":",
            linewidth=1.2,
            label=self.promise["label"],
        )
        names = list(self.others or {})
        for name, (median, bound) in self.promise["bounds"].items():
            i = names.index(name) if name in names else len(names)
            (self.bounds_[name],) = ax.plot(
                [median],
                [bound],
                linestyle="none",
                marker="v",
                markersize=8,
                markerfacecolor="none",
                markeredgecolor=colors[i % len(colors)],
                zorder=4,
                label=f"{name}: calibration bound {bound:.1f} %",
            )

    @classmethod
    @validated(
        {
            "report": [HasAttributes("a ProtocolReport", ["lengths", "operating_curve", "row"])],
            "baselines": ["array-like"],
            "others": [dict, None],
            "ax": AXES,
        }
    )
    def from_report(cls, report, *, baselines=(FIXED_TRAIN_LEN,), others=None, ax=None, **kwargs):
        """Draw the operating curve of a protocol report, with every method's point.

        Ours, the ablation, the baselines, and every other fitted method of the report
        (the query-adaptive and the calibrated rows) are points; the report's
        ``method_curves`` are curves; with a coverage promise (``report.coverage``), the
        Sects % asked is a line and each calibrated method's calibration bound a triangle at
        its median length.

        Parameters
        ----------
        report : ProtocolReport
            From :func:`~skvprseq.paper_protocol` (any object with ``lengths``,
            ``operating_curve``, ``row(name)`` returning rows with ``sects`` and
            ``median_length``, and ``ablation``, None or holding the row
            ``"Ours (no feat. sel.)"``; ``test_lengths`` and ``method_curves`` are used
            when present).
        baselines : sequence of str, default=("Fixed (Train Len)",)
            Report rows to mark as extra points; rows without a value (NaN) are skipped.
        others : dict of str to (float, float), optional
            More labelled ``(median_length, sects)`` points, e.g. a model trained on another
            traverse pair.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes (by default the report's name), and the
            keyword arguments of :meth:`plot`.

        Returns
        -------
        display : OperatingCurveDisplay
        """
        kwargs.setdefault("name", getattr(report, "name", None) or None)
        fitted = [m for m in getattr(report, "test_lengths", {}) if m not in (OURS, ABLATION)]
        owners = dict.fromkeys([*baselines, *fitted], report)
        ablation = getattr(report, "ablation", None)
        if ablation is not None:
            # A ProtocolReport finds the ablation's rows itself; other reports may nest them.
            owners = {ABLATION: ablation if hasattr(ablation, "row") else report, **owners}
        points = {}
        for name, owner in owners.items():
            row = owner.row(name)
            if np.isfinite(row.median_length) and np.isfinite(row.sects):
                points[name] = (row.median_length, row.sects)
        points.update(others or {})
        ours = report.row(OURS)
        return cls.from_predictions(
            report.lengths,
            report.operating_curve,
            ours=(ours.median_length, ours.sects),
            others=points,
            curves=dict(getattr(report, "method_curves", {})),
            promise=_promise_of(report, points),
            ax=ax,
            **kwargs,
        )

    @classmethod
    @validated(
        {
            "lengths": LENGTHS,
            "fixed_sects": ["array-like"],
            "ours": ["array-like"],
            "others": [dict, None],
            "curves": [dict, None],
            "promise": [dict, None],
            "name": NAME,
            "ax": AXES,
        }
    )
    def from_predictions(
        cls,
        lengths,
        fixed_sects,
        *,
        ours,
        others=None,
        curves=None,
        promise=None,
        name=None,
        ax=None,
        **kwargs,
    ):
        """Draw given Sects % values.

        Parameters
        ----------
        lengths : array-like of int, shape (n_lengths,)
            The fixed lengths, strictly increasing.
        fixed_sects : array-like of shape (n_lengths,)
            Sects % (0-100) of each fixed length.
        ours : tuple of (float, float)
            Our ``(median_length, sects)``.
        others : dict of str to (float, float), optional
            More labelled ``(median_length, sects)`` points.
        curves : dict of str to (array-like, array-like), optional
            More labelled curves: median lengths and Sects % (0-100) of equal lengths.
        promise : dict, optional
            A coverage promise: ``asked`` (Sects %), optionally ``label``, and ``bounds``
            (label to ``(median_length, lower bound)``).
        name : str, optional
            Title of the axes.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : OperatingCurveDisplay
        """
        lengths = check_lengths(lengths)
        fixed_sects = vector(fixed_sects, "fixed_sects")
        if fixed_sects.shape != lengths.shape:
            raise ValueError(
                f"fixed_sects must hold one Sects % per length ({len(lengths)}), got "
                f"{len(fixed_sects)}"
            )
        if fixed_sects.min() < 0 or fixed_sects.max() > 100:
            raise ValueError("fixed_sects must hold percentages in [0, 100]")
        others = {
            str(name): _point(point, f"others[{name!r}]") for name, point in (others or {}).items()
        }
        display = cls(
            lengths=lengths,
            fixed_sects=fixed_sects,
            ours=_point(ours, "ours"),
            others=others,
            curves={
                str(label): _curve(curve, f"curves[{label!r}]")
                for label, curve in (curves or {}).items()
            },
            promise=None if promise is None else _promise(promise),
            name=name,
        )
        return display.plot(ax=ax, **kwargs)


def _promise_of(report, points):
    """The coverage promise of a report, for the figure: None without one."""
    coverage = getattr(report, "coverage", None)
    if not coverage:
        return None
    level = coverage.get("confidence_level")
    at = "" if level is None else f" at confidence {level:g}"
    return {
        "asked": 100 * coverage["asked"],
        "label": f"coverage asked: {100 * coverage['asked']:g} %{at}",
        "bounds": {
            name: (points[name][0], found["criterion"])
            for name, found in coverage["methods"].items()
            if name in points
        },
    }
