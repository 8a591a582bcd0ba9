"""Small vector pictures for the reports: scatter, line and bar charts written as SVG text.

matplotlib costs about 0.25 s of CPU per two-panel picture here (its text layout and per-artist
drawing) and most of a second to import; a report of seven pictures spent most of a
``calibrate arm`` run on them. These charts need axes, ticks, labels, a legend and a few
hundred points per series, which SVG states directly: each series is one ``<path>`` element,
so a picture costs milliseconds. Every text is escaped; the pictures are embedded in the HTML
as ``data:image/svg+xml;base64`` images, which a browser shows without running anything in them.

Coordinates are in the caller's units (the reports use mm, degrees, volts, seconds); NaN points are
left out. A figure is a grid of panels (:func:`figure_svg`), each with its title, axis labels (with
their units) and legend.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass, field

import numpy as np

#: the colours of the series, in order: matplotlib's default cycle without its green and red, which the
#: reports keep for their verdicts (a failed page shows no green, a passing one no alarm in its pictures)
COLOURS = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf", "#393b79")
_FONT = "font-family='DejaVu Sans,Arial,sans-serif'"


def _text(value) -> str:
    """XML text and attribute values escaped (as xml.sax.saxutils.escape with the quotes, which imports urllib)."""
    return (str(value).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace("'", "&apos;")
            .replace('"', "&quot;"))


def nice_ticks(low: float, high: float, count: int = 6) -> np.ndarray:
    """Round tick values (1, 2 or 5 times a power of ten apart) covering [low, high] with about ``count`` ticks."""
    if not (math.isfinite(low) and math.isfinite(high)) or high <= low:
        return np.array([low if math.isfinite(low) else 0.0])
    raw = (high - low) / max(count - 1, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = min((m * power for m in (1.0, 2.0, 5.0, 10.0)), key=lambda candidate: abs(math.log(candidate / raw)))
    first = math.ceil(low / step - 1e-9) * step
    return np.arange(first, high + 1e-9 * step, step)


def _label(value: float, step: float) -> str:
    digits = max(0, -int(math.floor(math.log10(step) + 1e-9))) if step > 0 else 0
    text = f"{value:.{digits}f}"
    return "0" if text.strip("-0.") == "" else text.replace("-", "\u2212")


def _pairs(xs, ys) -> tuple:
    """x0, y0, x1, y1, ... as Python floats, for one %-format of a whole path (the same text as f-strings)."""
    return tuple(np.column_stack([np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)]).ravel().tolist())


@dataclass
class Panel:
    """One chart: its series in data units, drawn by :meth:`svg` into a box of the figure."""

    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    equal: bool = False                 #: one data unit is as long on both axes
    series: list = field(default_factory=list)
    message: str = ""                   #: shown instead of axes when the panel has nothing to draw
    xlim: tuple | None = None           #: fixed x limits (panels sharing an axis), else from the data

    def points(self, x, y, colour: str, label: str | None = None, size: float = 2.2) -> None:
        """Dots of diameter ``size`` px."""
        self.series.append(("points", np.asarray(x, float), np.asarray(y, float), colour, label, size))

    def line(self, x, y, colour: str, label: str | None = None, width: float = 1.0, dashed: bool = False) -> None:
        self.series.append(("line", np.asarray(x, float), np.asarray(y, float), colour, label, (width, dashed)))

    def cross(self, x: float, y: float, size: float = 10.0) -> None:
        """A black '+' of ``size`` px at a data point."""
        self.series.append(("cross", np.array([x], float), np.array([y], float), "#000", None, size))

    def hline(self, y: float, colour: str = "#000", width: float = 0.5) -> None:
        self.series.append(("hline", np.zeros(0), np.array([y], float), colour, None, width))

    def bars(self, x, heights, width: float, colour: str, label: str | None = None) -> None:
        """Bars centred at ``x``, ``width`` data units wide, from 0 to ``heights``."""
        x, h = np.asarray(x, float), np.asarray(heights, float)
        self.series.append(("bars", x, h, colour, label, width))

    def band(self, x, low, high, colour: str, opacity: float = 0.3, label: str | None = None) -> None:
        """The area between ``low`` and ``high`` over ``x`` (left open where either is NaN)."""
        x, low, high = (np.asarray(v, float) for v in (x, low, high))
        self.series.append(("band", x, np.stack([low, high]), colour, label, opacity))

    def spans(self, x, mask, colour: str, opacity: float = 0.15, label: str | None = None) -> None:
        """Full-height shading over the runs of ``mask`` (True) along the sorted ``x``."""
        self.series.append(("spans", np.asarray(x, float), np.asarray(mask, bool), colour, label, opacity))

    def _limits(self):
        xs, ys = [], []
        for kind, x, y, _, _, extra in self.series:
            if kind == "bars":
                xs += [x - extra / 2, x + extra / 2]
                ys += [y, np.zeros(1)]
            elif kind == "hline":
                ys.append(y)
            elif kind == "spans":
                xs.append(x)
            else:
                xs.append(x)
                ys.append(y)
        def span(parts):
            values = np.concatenate([np.ravel(p) for p in parts]) if parts else np.zeros(0)
            values = values[np.isfinite(values)]
            if values.size == 0:
                return 0.0, 1.0
            low, high = float(values.min()), float(values.max())
            if high - low < 1e-12 * max(abs(low), abs(high), 1.0):
                low, high = low - 0.5, high + 0.5
            pad = 0.05 * (high - low)
            return low - pad, high + pad
        return (tuple(self.xlim) if self.xlim is not None else span(xs)), span(ys)

    def svg(self, left: float, top: float, width: float, height: float) -> str:
        """The panel's SVG elements in the box (px) of the figure."""
        plot_left, plot_top = left + 62.0, top + 24.0
        plot_width, plot_height = width - 74.0, height - 64.0
        if self.message:
            return (f"<text x='{left + width / 2:.1f}' y='{top + 15:.1f}' font-size='12' text-anchor='middle' {_FONT}>"
                    f"{_text(self.title)}</text><text x='{left + width / 2:.1f}' y='{top + height / 2:.1f}' "
                    f"font-size='12' text-anchor='middle' fill='#555' {_FONT}>{_text(self.message)}</text>")
        (x0, x1), (y0, y1) = self._limits()
        if self.equal:
            scale = max((x1 - x0) / plot_width, (y1 - y0) / plot_height)
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            x0, x1 = cx - scale * plot_width / 2, cx + scale * plot_width / 2
            y0, y1 = cy - scale * plot_height / 2, cy + scale * plot_height / 2

        def px(x):
            return plot_left + (np.asarray(x) - x0) / (x1 - x0) * plot_width

        def py(y):
            return plot_top + (y1 - np.asarray(y)) / (y1 - y0) * plot_height

        out = [f"<rect x='{plot_left:.1f}' y='{plot_top:.1f}' width='{plot_width:.1f}' height='{plot_height:.1f}' "
               "fill='#fff' stroke='#000' stroke-width='0.8'/>"]
        for axis, (low, high) in (("x", (x0, x1)), ("y", (y0, y1))):
            ticks = nice_ticks(low, high)
            step = float(ticks[1] - ticks[0]) if len(ticks) > 1 else 1.0
            for value in ticks:
                label = _text(_label(float(value), step))
                if axis == "x":
                    at = float(px(value))
                    out.append(f"<line x1='{at:.1f}' y1='{plot_top + plot_height:.1f}' x2='{at:.1f}' "
                               f"y2='{plot_top + plot_height + 4:.1f}' stroke='#000' stroke-width='0.8'/>"
                               f"<text x='{at:.1f}' y='{plot_top + plot_height + 16:.1f}' font-size='10' "
                               f"text-anchor='middle' {_FONT}>{label}</text>")
                else:
                    at = float(py(value))
                    out.append(f"<line x1='{plot_left - 4:.1f}' y1='{at:.1f}' x2='{plot_left:.1f}' y2='{at:.1f}' "
                               f"stroke='#000' stroke-width='0.8'/><text x='{plot_left - 6:.1f}' y='{at + 3.5:.1f}' "
                               f"font-size='10' text-anchor='end' {_FONT}>{label}</text>")
        clip = f"clip{int(left)}_{int(top)}"
        out.append(f"<clipPath id='{clip}'><rect x='{plot_left:.1f}' y='{plot_top:.1f}' width='{plot_width:.1f}' "
                   f"height='{plot_height:.1f}'/></clipPath><g clip-path='url(#{clip})'>")
        for kind, x, y, colour, _, extra in self.series:
            if kind == "spans":
                out += _spans(x, y, px, plot_top, plot_height, colour, extra)
            elif kind == "band":
                out += _band(px(x), py(y[0]), py(y[1]), colour, extra)
            elif kind == "points":
                keep = np.isfinite(x) & np.isfinite(y)
                path = ("M%.1f %.1fh0" * int(keep.sum())) % _pairs(px(x[keep]), py(y[keep]))   # one C-level format
                out.append(f"<path d='{path}' stroke='{colour}' stroke-width='{extra:g}' stroke-linecap='round'/>")
            elif kind == "line":
                keep = np.isfinite(x) & np.isfinite(y)
                width_, dashed = extra
                points = " ".join(["%.1f,%.1f"] * int(keep.sum())) % _pairs(px(x[keep]), py(y[keep]))
                dash = " stroke-dasharray='5,3'" if dashed else ""
                out.append(f"<polyline points='{points}' fill='none' stroke='{colour}' stroke-width='{width_:g}'{dash}/>")
            elif kind == "cross":
                a, b, h = float(px(x[0])), float(py(y[0])), extra / 2
                out.append(f"<path d='M{a - h:.1f} {b:.1f}H{a + h:.1f}M{a:.1f} {b - h:.1f}V{b + h:.1f}' stroke='#000' "
                           "stroke-width='1.2'/>")
            elif kind == "hline":
                b = float(py(y[0]))
                out.append(f"<line x1='{plot_left:.1f}' y1='{b:.1f}' x2='{plot_left + plot_width:.1f}' y2='{b:.1f}' "
                           f"stroke='{colour}' stroke-width='{extra:g}'/>")
            elif kind == "bars":
                for a, h in zip(x, y):
                    if not (math.isfinite(a) and math.isfinite(h)):
                        continue
                    left_, right_ = float(px(a - extra / 2)), float(px(a + extra / 2))
                    top_, bottom_ = sorted((float(py(h)), float(py(0.0))))
                    out.append(f"<rect x='{left_:.1f}' y='{top_:.1f}' width='{right_ - left_:.1f}' "
                               f"height='{bottom_ - top_:.1f}' fill='{colour}'/>")
        out.append("</g>")
        out.append(f"<text x='{plot_left + plot_width / 2:.1f}' y='{top + 15:.1f}' font-size='12' text-anchor='middle' "
                   f"{_FONT}>{_text(self.title)}</text>")
        out.append(f"<text x='{plot_left + plot_width / 2:.1f}' y='{top + height - 8:.1f}' font-size='11' "
                   f"text-anchor='middle' {_FONT}>{_text(self.xlabel)}</text>")
        mid = plot_top + plot_height / 2
        out.append(f"<text x='{left + 14:.1f}' y='{mid:.1f}' font-size='11' text-anchor='middle' "
                   f"transform='rotate(-90 {left + 14:.1f} {mid:.1f})' {_FONT}>{_text(self.ylabel)}</text>")
        out.append(self._legend(plot_left + plot_width, plot_top))
        return "".join(out)

    def _legend(self, right: float, top: float) -> str:
        entries = [(colour, label, kind, extra) for kind, _, _, colour, label, extra in self.series
                   if label is not None]
        if not entries:
            return ""
        width = 24.0 + 6.2 * max(len(label) for _, label, _, _ in entries)
        left = right - width - 6
        out = [f"<rect x='{left:.1f}' y='{top + 6:.1f}' width='{width:.1f}' height='{14 * len(entries) + 6:.1f}' "
               "fill='#fff' fill-opacity='0.85' stroke='#ccc'/>"]
        for k, (colour, label, kind, extra) in enumerate(entries):
            y = top + 18 + 14 * k
            if kind in ("bars", "band", "spans"):
                opacity = f" fill-opacity='{extra:g}'" if kind != "bars" else ""
                swatch = f"<rect x='{left + 5:.1f}' y='{y - 8:.1f}' width='10' height='8' fill='{colour}'{opacity}/>"
            else:
                swatch = f"<circle cx='{left + 10:.1f}' cy='{y - 4:.1f}' r='3' fill='{colour}'/>"
            out.append(f"{swatch}<text x='{left + 20:.1f}' y='{y:.1f}' font-size='9' {_FONT}>{_text(label)}</text>")
        return "".join(out)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))


def _spans(x, mask, px, top: float, height: float, colour: str, opacity: float) -> list[str]:
    """Rectangles over the runs of ``mask``, each reaching half a sample step beyond its first and last x."""
    if x.size == 0:
        return []
    half = 0.5 * (float(np.median(np.diff(x))) if x.size > 1 else 1.0)
    out = []
    for a, b in _runs(mask):
        left_, right_ = float(px(x[a] - half)), float(px(x[b] + half))
        out.append(f"<rect x='{left_:.1f}' y='{top:.1f}' width='{max(right_ - left_, 0.5):.1f}' height='{height:.1f}' "
                   f"fill='{colour}' fill-opacity='{opacity:g}'/>")
    return out


def _band(x, low, high, colour: str, opacity: float) -> list[str]:
    """A filled polygon between ``low`` and ``high`` (px) for each run of finite values."""
    out = []
    for a, b in _runs(np.isfinite(x) & np.isfinite(low) & np.isfinite(high)):
        forward = " ".join(["%.1f,%.1f"] * (b - a + 1)) % _pairs(x[a:b + 1], high[a:b + 1])
        back = " ".join(["%.1f,%.1f"] * (b - a + 1)) % _pairs(x[a:b + 1][::-1], low[a:b + 1][::-1])
        out.append(f"<polygon points='{forward} {back}' fill='{colour}' fill-opacity='{opacity:g}' stroke='none'/>")
    return out


def figure_svg(panels, width: float = 840.0, height: float = 336.0, columns: int | None = None) -> str:
    """An SVG document of ``panels`` in rows of ``columns`` (default: all in one row), ``width`` px wide and
    ``height`` px per row."""
    columns = max(1, columns or len(panels))
    rows = max(1, math.ceil(len(panels) / columns))
    share = width / columns
    body = "".join(panel.svg((k % columns) * share, (k // columns) * height, share, height)
                   for k, panel in enumerate(panels))
    height = height * rows
    return (f"<svg xmlns='http://www.w3.org/2000/svg' width='{width:g}' height='{height:g}' "
            f"viewBox='0 0 {width:g} {height:g}'><rect width='100%' height='100%' fill='#fff'/>{body}</svg>")


def svg_base64(text: str) -> str:
    """An SVG document as base64 for a ``data:image/svg+xml;base64,`` URL."""
    return base64.b64encode(text.encode("utf-8")).decode("ascii")
