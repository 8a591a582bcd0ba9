"""Terminal layout of the summaries (``calibrate.io.text.wrapped``) and the numbers people read (``fixed``)."""

from __future__ import annotations

from click.testing import CliRunner
from conftest import REPO

from calibrate.io.text import TERMINAL_WIDTH, fixed, wrapped
from cli import main


def test_a_long_prose_line_is_wrapped_at_spaces_and_loses_no_word():
    line = "  warning: " + " ".join(f"word{k}" for k in range(60))
    out = wrapped([line], width=40)
    assert len(out) > 1 and all(len(part) <= 40 for part in out)
    assert out[0].startswith("  warning: ") and all(part.startswith("    ") for part in out[1:])
    assert " ".join(part.strip() for part in out) == line.strip()


def test_table_rows_short_lines_and_one_long_word_stay_as_they_are():
    row = "sweep 1      500        0    0.311    0.317    0.300       1.02  L1_A 0.3" + " x" * 30
    path = "/" + "a" * 150
    lines = [row, "| a | b |" + " c" * 80, "short", path]
    assert wrapped(lines, width=60) == lines


def test_fixed_never_prints_a_signed_zero():
    assert fixed(-2e-7, 3) == "0.000" and fixed(-0.0, 4) == "0.0000" and fixed(-0.0006, 3) == "-0.001"


def test_the_arm_summary_fits_the_terminal_width(tmp_path):
    """Every line of `calibrate arm`'s summary fits 100 columns but the `wrote ...` line (a path)."""
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples/ur5"), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    joined = " ".join(line.strip() for line in lines)
    assert "declare a [scale_bar] to fix it)" in joined and "no action needed" in joined   # wrapped, not cut
    assert [line for line in lines if len(line) > TERMINAL_WIDTH and not line.startswith("wrote ")] == []
