"""DH table writers: ``dh.csv`` for machines and ``dh.md`` for people (mm and degrees).

Each row puts the calibrated value beside the nominal one and their difference, like the seed
thesis' Tables 5.2 and 5.6. Angles are differences wrapped to (-180, 180] deg.
"""

from __future__ import annotations

import csv
import io
import math

from ..io.text import fixed, markdown_text
from ..kinematics.chain import REVOLUTE, DHRow

_PARAMS = (("a", "mm", 1e3), ("alpha", "deg", 180 / math.pi), ("d", "mm", 1e3), ("theta", "deg", 180 / math.pi),
           ("beta", "deg", 180 / math.pi))


def _difference(name: str, calibrated: float, nominal: float) -> float:
    diff = calibrated - nominal
    if name in ("alpha", "theta", "beta"):
        diff = (diff + math.pi) % (2 * math.pi) - math.pi
    return diff


def dh_csv_text(rows: list[DHRow], nominal: list[DHRow], std: list) -> str:
    """CSV: per joint and parameter, nominal, calibrated, difference and standard deviation."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    header = ["joint", "name", "type", "convention"]
    for name, unit, _ in _PARAMS:
        header += [f"{name}_nominal_{unit}", f"{name}_{unit}", f"{name}_diff_{unit}", f"{name}_std_{unit}"]
    writer.writerow(header)
    for k, (row, ref) in enumerate(zip(rows, nominal)):
        line = [k + 1, row.name, row.kind, row.convention]
        spread = std[k] or {}
        for name, _, scale in _PARAMS:
            value, reference = getattr(row, name), getattr(ref, name)
            deviation = spread.get(name)
            line += [fixed(reference * scale, 6), fixed(value * scale, 6), fixed(_difference(name, value, reference) * scale, 6),
                     "" if deviation is None else fixed(deviation * scale, 6)]
        writer.writerow(line)
    return buffer.getvalue()


_MARKS = {"convention": " (c)", "gauge": " (g)", "identified": ""}


def dh_markdown_text(rows: list[DHRow], nominal: list[DHRow], std: list, *, title: str, notes: list[str],
                     status: list | None = None) -> str:
    """Markdown tables: nominal, calibrated (with standard deviations) and the difference.

    A calibrated value the data does not determine is marked (c), fixed by the convention, or
    (g), the gauge taken from the nominal model. Names, the title and the notes are escaped: a
    joint name shows as written, never as Markdown or HTML.
    """
    md = markdown_text
    def table(caption, values, with_std=False):
        lines = [f"### {caption}", "", "| joint | a [mm] | alpha [deg] | d [mm] | theta [deg] | beta [deg] | convention |",
                 "|---|---|---|---|---|---|---|"]
        for k, row in enumerate(values):
            cells = []
            for name, _, scale in _PARAMS:
                value = getattr(row, name) * scale
                deviation = (std[k] or {}).get(name) if with_std else None
                digits = 3 if name in ("a", "d") else 4
                cell = fixed(value, digits)
                if deviation is not None:
                    cell += f" ± {fixed(deviation * scale, digits)}"
                if with_std and status:
                    cell += _MARKS.get(status[k][name], f" ({md(status[k][name])})")
                cells.append(cell)
            lines.append(f"| {k + 1} {md(row.name)} | " + " | ".join(cells) + f" | {md(row.convention)} |")
        return lines

    lines = [f"# {md(title)}", ""]
    lines += table("Nominal", nominal) + [""]
    lines += table("Calibrated (± one standard deviation)", rows, with_std=True) + [""]
    lines += ["### Calibrated minus nominal", "", "| joint | Δa [mm] | Δalpha [deg] | Δd [mm] | Δtheta [deg] | Δbeta [deg] |",
              "|---|---|---|---|---|---|"]
    for k, (row, ref) in enumerate(zip(rows, nominal)):
        cells = [fixed(_difference(name, getattr(row, name), getattr(ref, name)) * scale, 3 if name in ('a', 'd') else 4)
                 for name, _, scale in _PARAMS]
        lines.append(f"| {k + 1} {md(row.name)} | " + " | ".join(cells) + " |")
    lines += ["", "(c) fixed by the convention (d between parallel axes, beta outside Hayati rows); (g) gauge: the "
              "nominal's value, which the data cannot fix (where frame 0 sits on axis 1, and the last row). Neither is measured."]
    lines += [""] + [f"- {md(note)}" for note in notes]
    kinds = {row.kind for row in rows}
    if kinds != {REVOLUTE}:
        lines.append("- For a prismatic joint `d` is the offset added to the reading; for a revolute joint `theta` is.")
    return "\n".join(lines) + "\n"
