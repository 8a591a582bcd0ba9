"""bench/hand.py --independent runs (quick: one 600-frame session), so it cannot rot."""

from __future__ import annotations

import json

from support import load_bench


def test_hand_bench_independent_quick_reports_bias_and_coverage_per_parameter(tmp_path, capsys):
    bench = load_bench("hand")
    assert bench.main(["--independent", "--quick", "--json", str(tmp_path / "hand.json")]) == 0
    assert "bias/std" in capsys.readouterr().out
    (name, row), = json.loads((tmp_path / "hand.json").read_text()).items()
    assert name == "together, 0.3 mm" and row["fingers"] == 5
    assert all(len(row[key]) == 3 for key in ("bias_mm", "bias_over_std", "coverage", "worst_mm", "thesis_rms_mm"))
    # the default's worst a_k error is below the thesis procedure's RMS error of the same parameter
    assert all(w < t for w, t in zip(row["worst_mm"], row["thesis_rms_mm"])), row
