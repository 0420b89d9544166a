"""The report's charts as inline SVG (matplotlib): no script, prints sharp, a few kB each.

Text stays text (svg.fonttype none: the browser's own font, no glyph outlines) and ids
are salted, so the same data gives the same bytes. Each chart's size does not grow
with the number of outages (distributions are summarised) except the hard-logs
scatter, one dot a log. Legends stand outside the axes, where no data can be under them;
configurations are named by their outages' length (`label`), as the page names them.
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence

import numpy as np

from ..merge import BASELINE
from .data import LogScore, Outages, Worst

HOLD_COLOUR = "#9a9a9a"
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
MEAN_MARKER = {"marker": "o", "markersize": 3, "markerfacecolor": "white", "markeredgecolor": "k"}
STYLE = {
    "svg.fonttype": "none",
    "svg.hashsalt": "gpsg-viz-report",
    "font.size": 9,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.color": "#e6e6e6",
    "axes.axisbelow": True,
}


def colour(method: str, methods: Sequence[str]) -> str:
    if method == BASELINE:
        return HOLD_COLOUR
    others = [m for m in methods if m != BASELINE]
    return COLOURS[others.index(method) % len(COLOURS)] if method in others else COLOURS[0]


def _svg(figure) -> str:
    buffer = io.StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None}, bbox_inches="tight")
    text = buffer.getvalue()
    text = text[text.index("<svg") :]  # no XML prolog or doctype inside the HTML
    # nor any URL: namespaces are implied inline in HTML, and the metadata is not shown
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    return re.sub(r'\s+xmlns(:\w+)?="[^"]*"', "", text)


def _figure(width: float, height: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def label(outages: Outages) -> str:
    """A configuration as a reader names it: by its outages' length."""
    return f"{outages.length_s:g} s outages" if outages.length_s else "the --outage windows"


def labels(configurations: Sequence[Outages]) -> dict[str, str]:
    """Each configuration's key -> its label, the key added where two share a label."""
    named = [label(c) for c in configurations]
    return {
        c.key: name if named.count(name) == 1 else f"{name} ({c.key})"
        for c, name in zip(configurations, named, strict=True)
    }


def methods_of(outages: Outages) -> list[str]:
    """Methods in a stable order, hold last (it is drawn beside each of the others)."""
    return sorted(outages.end_abs_kmh, key=lambda m: (m == BASELINE, m))


def distribution(outages: Outages) -> str:
    """Each method's end-of-outage error over every outage, hold's box beside each one."""
    import matplotlib

    methods = [m for m in methods_of(outages) if m != BASELINE] or [BASELINE]
    hold = outages.end_abs_kmh.get(BASELINE)
    with matplotlib.rc_context(STYLE):
        figure = _figure(max(4.0, 0.9 * len(methods) + 1.5), 3.0)
        axes = figure.add_subplot()
        for index, method in enumerate(methods):
            pairs = [(method, -0.18 if hold else 0.0)] + ([(BASELINE, 0.18)] if hold else [])
            for name, offset in pairs:
                data = outages.end_abs_kmh[name]
                parts = axes.boxplot(
                    [data],
                    positions=[index + offset],
                    widths=0.32,
                    whis=(5, 95),
                    showfliers=False,
                    showmeans=True,
                    patch_artist=True,
                    meanprops=MEAN_MARKER,
                    medianprops={"color": "black"},
                )
                parts["boxes"][0].set_facecolor(colour(name, methods_of(outages)))
                axes.plot(index + offset, max(data), marker="x", color="#444", markersize=4)
        axes.set_xticks(range(len(methods)), methods)
        axes.set_xlim(-0.6, len(methods) - 0.4)
        axes.set_ylabel("|error| at the outage's end, km/h")
        axes.set_ylim(bottom=0)
        if hold:
            axes.plot([], [], "s", color=HOLD_COLOUR, label="hold, same outages")
        axes.plot([], [], ls="none", label="mean", **MEAN_MARKER)
        axes.plot([], [], "x", color="#444", markersize=4, label="worst")
        # above the axes, in a row: nothing drawn there for it to cover
        axes.legend(
            loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=3, fontsize=8, frameon=False
        )
        return _svg(figure)


def error_in_time(configurations: Sequence[Outages]) -> str:
    """Median (solid) and 90th percentile (dashed) error against time into the outage, at every
    second, one panel per swept outage length. Each outage counts at every second it lasts
    (its last epoch standing for its end), so the curve never changes which outages it is
    over; documents without the error by second give their marks (10, 30, 60 s) instead."""
    import matplotlib

    shown = [c for c in configurations if c.by_s_kmh or any(c.at_kmh.values())]
    with matplotlib.rc_context(STYLE):
        figure = _figure(max(4.5, 3.4 * len(shown)), 3.0)
        # each panel its own scale: a shared one, fixed by the first panel's limits, cut
        # the longer outages' curves off at the shorter ones' top
        panels = figure.subplots(1, max(1, len(shown)), squeeze=False)[0]
        for axes, outages in zip(panels, shown, strict=False):
            methods = methods_of(outages)
            for method in methods:
                curve = _curve(outages, method)
                if curve is None:
                    continue
                seconds, medians, p90 = curve
                marked = [i for i, s in enumerate(seconds) if s in MARKED_S] or None
                tint = colour(method, methods)
                width = 2.2 if method == BASELINE else 1.4
                axes.plot(
                    seconds, medians, "-o", color=tint, lw=width, ms=3, label=method,
                    markevery=marked if len(seconds) > len(MARKED_S) else None,
                )  # fmt: skip
                axes.plot(seconds, p90, "--", color=tint, lw=1.0, alpha=0.8)
            axes.set_title(label(outages), fontsize=9)
            axes.set_xlabel("time into the outage, s")
            axes.set_xlim(left=0)
            axes.set_ylim(bottom=0)
        panels[0].set_ylabel("|speed error|, km/h")
        if shown:
            handles, labels = panels[-1].get_legend_handles_labels()
            figure.legend(handles, labels, loc="outside right upper", fontsize=7, frameon=False)
        return _svg(figure)


MARKED_S = (10, 30, 60)  # the seconds the curve marks with a dot (the tables' marks)


def _curve(outages: Outages, method: str) -> tuple[list[float], list[float], list[float]] | None:
    """(seconds, median, 90th percentile) of the method's error: at every second with a value
    where the documents give it, else at the marks."""
    by_s = outages.by_s_kmh.get(method)
    if by_s is not None and by_s.size:
        counted = np.isfinite(by_s).any(axis=0)
        columns = np.flatnonzero(counted)
        if columns.size:
            values = by_s[:, columns].astype(np.float64)
            return (
                (columns + 1).astype(float).tolist(),
                np.nanmedian(values, axis=0).tolist(),
                np.nanpercentile(values, 90, axis=0).tolist(),
            )
    marks = sorted(outages.at_kmh.get(method, {}).items(), key=lambda m: _mark(m[0]))
    if not marks:
        return None
    return (
        [_mark(m) for m, _ in marks],
        [float(np.median(v)) for _, v in marks],
        [float(np.percentile(v, 90)) for _, v in marks],
    )


def _mark(text: str) -> float:
    try:
        return float(text.rstrip("s"))
    except ValueError:
        return float("nan")


def hard_logs(scores: Sequence[LogScore], names: dict[str, str] | None = None) -> str:
    """Per log, its best method's mean end error against hold's: above the line hold won.
    `names`: each configuration's label (`labels`), for the legend."""
    import matplotlib

    names = names or {}
    with matplotlib.rc_context(STYLE):
        figure = _figure(4.6, 3.4)
        axes = figure.add_subplot()
        configurations = sorted({s.configuration for s in scores})
        for index, key in enumerate(configurations):
            mine = [s for s in scores if s.configuration == key]
            axes.scatter(
                [s.hold_kmh for s in mine],
                [s.best_kmh for s in mine],
                s=10,
                alpha=0.7,
                color=COLOURS[index % len(COLOURS)],
                label=names.get(key, key),
                linewidths=0,
                rasterized=len(scores) > 5000,  # past that, one image beats many circles
            )
        top = max([max(s.hold_kmh, s.best_kmh) for s in scores] or [1.0]) * 1.05
        axes.plot([0, top], [0, top], color="#555", lw=0.8, ls=":")
        axes.set_xlim(0, top)
        axes.set_ylim(0, top)
        axes.set_xlabel("hold: mean |error| at the end, km/h")
        axes.set_ylabel("best method: mean |error| at the end, km/h")
        if configurations:  # beside the axes, where no dot can be under it
            figure.legend(loc="outside right upper", fontsize=7, frameon=False, markerscale=2)
        return _svg(figure)


def window(worst: Worst) -> str:
    """A plain plot of one worst window: every method's error at its end, hold in grey."""
    import matplotlib

    methods = sorted(worst.end_abs_kmh, key=lambda m: (m == BASELINE, m))
    with matplotlib.rc_context(STYLE):
        figure = _figure(3.6, 0.35 * max(len(methods), 2) + 0.7)
        axes = figure.add_subplot()
        values = [worst.end_abs_kmh[m] for m in methods]
        axes.barh(methods, values, color=[colour(m, methods) for m in methods])
        axes.invert_yaxis()
        axes.set_xlabel("|error| at the outage's end, km/h")
        axes.grid(axis="y", visible=False)
        return _svg(figure)
