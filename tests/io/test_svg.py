"""The reports' SVG charts (calibrate.io.svg): well-formed, escaped, round ticks, true aspect."""

from __future__ import annotations

import base64
import re
import xml.dom.minidom

import numpy as np

from calibrate.io.svg import Panel, figure_svg, nice_ticks, svg_base64


def test_ticks_are_round_and_cover_the_range():
    np.testing.assert_allclose(nice_ticks(-1730.0, 1020.0), [-1500, -1000, -500, 0, 500, 1000])
    np.testing.assert_allclose(nice_ticks(0.013, 0.094), [0.02, 0.04, 0.06, 0.08])
    assert len(nice_ticks(3.0, 3.0)) == 1


def test_a_hostile_label_is_text_and_the_document_parses():
    panel = Panel(title="<script>alert(1)</script>", xlabel="x & y", ylabel="'quoted'")
    panel.points([0, 1, np.nan], [0, 1, 2], "#123456", label="</text><script>alert(2)</script>")
    text = figure_svg([panel])
    document = xml.dom.minidom.parseString(text)
    assert not document.getElementsByTagName("script")
    texts = [node.firstChild.data for node in document.getElementsByTagName("text") if node.firstChild]
    assert "<script>alert(1)</script>" in texts and "</text><script>alert(2)</script>" in texts
    assert base64.b64decode(svg_base64(text)).decode() == text
    path = [p.getAttribute("d") for p in document.getElementsByTagName("path") if p.getAttribute("stroke") == "#123456"]
    assert path[0].count("M") == 2  # the NaN point is left out


def test_equal_aspect_draws_a_circle_round():
    panel = Panel(equal=True)
    t = np.linspace(0, 2 * np.pi, 400)
    panel.line(3.0 + 2.0 * np.cos(t), -1.0 + 0.5 * 4 * np.sin(t), "#000")   # a circle of radius 2
    text = figure_svg([panel], width=600, height=300)
    points = re.search(r"<polyline points='([^']+)'", text).group(1)
    xy = np.array([[float(v) for v in pair.split(",")] for pair in points.split()])
    width, height = np.ptp(xy[:, 0]), np.ptp(xy[:, 1])
    assert abs(width - height) < 0.2 and width > 100


def test_text_is_escaped_as_xml_with_both_quotes():
    from xml.sax.saxutils import escape

    from calibrate.io.svg import _text

    for value in ["a<b>&c\"d'e", "&amp; already", "plain", 1.5, "'", '"']:
        assert _text(value) == escape(str(value), {"'": "&apos;", '"': "&quot;"})
    assert _text("it's \"x\"") == "it&apos;s &quot;x&quot;"


def test_points_and_lines_are_written_to_a_tenth_of_a_pixel_in_their_order():
    """The dots' path and the polyline hold each finite point once, x then y, each to one decimal (the
    %-format the writer uses is the f-string's: '-0.0' and rounding included)."""
    rng = np.random.default_rng(4)
    x, y = rng.normal(size=40), rng.normal(size=40)
    x[[3, 17]] = np.nan
    panel = Panel()
    panel.points(x, y, "#111111")
    panel.line(x, y, "#222222")
    document = xml.dom.minidom.parseString(figure_svg([panel]))
    dots = next(p.getAttribute("d") for p in document.getElementsByTagName("path") if p.getAttribute("stroke") == "#111111")
    line = document.getElementsByTagName("polyline")[0].getAttribute("points")
    assert re.fullmatch(r"(M-?\d+\.\d -?\d+\.\dh0){38}", dots)
    assert re.fullmatch(r"-?\d+\.\d,-?\d+\.\d( -?\d+\.\d,-?\d+\.\d){37}", line)
    pairs = [tuple(map(float, pair.split(","))) for pair in line.split()]
    assert pairs == [tuple(map(float, m)) for m in re.findall(r"M(-?[\d.]+) (-?[\d.]+)h0", dots)]
    keep = np.isfinite(x)
    assert np.all(np.diff([a for a, _ in pairs])[np.diff(x[keep]) > 0.05] > 0)   # x in the points' order


def test_a_grid_puts_its_panels_in_rows_and_a_message_panel_has_no_axes():
    panels = [Panel(title=f"p{k}") for k in range(5)]
    for panel in panels[:4]:
        panel.points([0, 1], [0, 1], "#111111")
    panels[4].message = "no sensor"
    document = xml.dom.minidom.parseString(figure_svg(panels, width=900, height=200, columns=3))
    assert document.documentElement.getAttribute("height") == "400"                  # two rows of 200 px
    frames = [(float(r.getAttribute("x")), float(r.getAttribute("y"))) for r in document.getElementsByTagName("rect")
              if r.getAttribute("stroke") == "#000"]
    assert frames == [(62.0, 24.0), (362.0, 24.0), (662.0, 24.0), (62.0, 224.0)]     # the message panel: none
    texts = [node.firstChild.data for node in document.getElementsByTagName("text") if node.firstChild]
    assert "no sensor" in texts and "p4" in texts


def test_a_band_breaks_at_nan_and_spans_shade_each_run():
    panel = Panel(xlim=(0.0, 9.0))
    x = np.arange(10.0)
    low, high = x - 1, x + 1
    low[4] = np.nan
    panel.band(x, low, high, "#123456", 0.3, label="band")
    mask = np.array([1, 1, 0, 0, 1, 0, 0, 0, 1, 1], bool)
    panel.spans(x, mask, "#654321", 0.2, label="shade")
    document = xml.dom.minidom.parseString(figure_svg([panel]))
    polygons = document.getElementsByTagName("polygon")
    assert [len(p.getAttribute("points").split()) for p in polygons] == [2 * 4, 2 * 5]   # frames 0-3 and 5-9
    shades = [r for r in document.getElementsByTagName("rect") if r.getAttribute("fill") == "#654321"
              and r.getAttribute("height") != "8"]                                     # (not the legend's swatch)
    widths = np.array([float(r.getAttribute("width")) for r in shades])
    np.testing.assert_allclose(widths / widths[1], [2, 1, 2], atol=0.02)   # each run half a step beyond its ends
    assert {r.getAttribute("fill-opacity") for r in shades} == {"0.2"}


def test_the_series_colours_hold_no_green():
    """Green is the ok banner's colour: a failed page must show none, pictures included."""
    from calibrate.io.svg import COLOURS

    for colour in COLOURS:
        r, g, b = (int(colour[k:k + 2], 16) for k in (1, 3, 5))
        assert g - max(r, b) <= 40, colour
