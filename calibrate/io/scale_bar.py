"""``[scale_bar]`` of session.toml: two markers a known distance apart (a scale bar or a wand), validated."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .declaration import capture_file, check_keys, fail, number, shown, table


@dataclass(frozen=True)
class ScaleBar:
    """``[scale_bar]``: two markers a known distance apart (a scale bar or a wand), SI."""

    markers: tuple[str, str]
    length: float                #: m
    std: float                   #: m, the declared length's standard deviation (its certificate)
    capture: Path | None = None  #: a capture of its own; None: every capture of the session holding both markers


#: a scale bar shorter than this, or a declared std beyond this share of its length, is refused (a unit mistake)
SCALE_BAR_SHORTEST, SCALE_BAR_WORST = 0.05, 0.01
#: ... and one longer than this, m: scale bars and wands are 0.1-2 m, both markers lie in the capture volume
#: (a room, or a laser tracker's few metres about an arm); 1e12 mm scaled every capture out of any workspace
SCALE_BAR_LONGEST = 10.0


def scale_bar_from_toml(path: Path, value, allow_outside: bool, taken=()) -> ScaleBar:
    """``[scale_bar]``: ``markers`` (two labels), ``length_mm``, ``std_mm`` and optionally ``capture``."""
    entry = table(path, "scale_bar", value, "a [scale_bar] table with markers, length_mm and std_mm")
    check_keys(path, "scale_bar", entry, {"markers", "length_mm", "std_mm", "capture"},
               required={"markers", "length_mm", "std_mm"})
    labels = entry["markers"]
    if (not isinstance(labels, list) or len(labels) != 2 or not all(isinstance(v, str) and v for v in labels)
            or labels[0] == labels[1]):
        raise fail(path, "scale_bar: markers", f"expected the labels of two different markers, found {shown(labels)}")
    length = number(path, "scale_bar: length_mm", entry["length_mm"], "the bar's length in mm") * 1e-3
    std = number(path, "scale_bar: std_mm", entry["std_mm"], "the standard deviation of its length in mm") * 1e-3
    if not SCALE_BAR_SHORTEST <= length <= SCALE_BAR_LONGEST:
        raise fail(path, "scale_bar: length_mm", f"expected the distance of the two markers in mm, "
                   f"{SCALE_BAR_SHORTEST * 1e3:g} to {SCALE_BAR_LONGEST * 1e3:g} mm (shorter gives no useful scale; "
                   f"no bar or wand is longer, both markers lie in the capture volume), found {shown(entry['length_mm'])}")
    if not 0.0 < std <= SCALE_BAR_WORST * length:
        raise fail(path, "scale_bar: std_mm", f"expected a positive standard deviation in mm, at most "
                   f"{100 * SCALE_BAR_WORST:g} % of the length, found {entry['std_mm']!r}")
    capture = None
    if "capture" in entry:
        capture = capture_file(path, "scale_bar: capture", entry["capture"], allow_outside=allow_outside, taken=taken)
    return ScaleBar(markers=(labels[0], labels[1]), length=length, std=std, capture=capture)
