"""bench/correct.py runs (quick mode), so it cannot rot, and its table holds what the README says of it."""

from __future__ import annotations

import json

from support import load_bench


def test_correct_bench_quick_prints_the_table_and_writes_json(tmp_path, capsys):
    bench = load_bench("correct")
    assert bench.main(["--quick", "--json", str(tmp_path / "correct.json")]) == 0
    printed = capsys.readouterr().out
    assert "frames/s" in printed and "RMS tracked" in printed
    table = json.loads((tmp_path / "correct.json").read_text())
    assert set(table) == {"cup", "plate", "bottle"}
    for name, variants in table.items():
        for label, row in variants.items():
            assert row["consistent_after_pct"] > row["consistent_before_pct"] + 10, (name, label)
            assert row["touching_consistent_pct"] >= 85, (name, label)
            assert row["rms_corrected_mm"] <= row["rms_tracked_mm"] + 0.05, (name, label)
            assert row["frames_per_second"] > 0, (name, label)      # the 60 Hz target is the table's, not a test's
        assert variants["orient 0"]["rms_corrected_mm"] < variants["orient 0"]["rms_tracked_mm"], name
