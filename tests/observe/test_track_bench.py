"""bench/track.py runs (quick mode), so it cannot rot, and its table says what docs/benchmarks.md says."""

from __future__ import annotations

import json

from support import load_bench


def test_track_bench_quick_prints_the_tables_and_writes_json(tmp_path, capsys):
    bench = load_bench("track")
    assert bench.main(["--quick", "--json", str(tmp_path / "track.json")]) == 0
    printed = capsys.readouterr().out
    assert "During the full-occlusion gaps" in printed and "x real time (CPU)" in printed
    results = json.loads((tmp_path / "track.json").read_text())
    table = results["accuracy"]["table"]
    assert set(table) == {"none", "m1m3", "all"}
    for case, methods in table.items():
        thesis, default = methods["thesis"]["rms_deg"], methods["default"]["rms_deg"]
        assert all(d <= t for d, t in zip(default, thesis)), (case, default, thesis)
        assert 0.8 <= methods["default"]["nis_markers"] <= 1.25
    gaps = results["accuracy"]["gaps"]["thesis"]
    # the seed's filter carries abduction on at its rate when the markers vanish
    assert abs(gaps["theta1_moved_deg"] - gaps["rate_times_gap_deg"]) < 0.3 * gaps["rate_times_gap_deg"]
    assert results["speed"][0]["method"] == "default" and results["speed"][0]["realtime_cpu"] > 1
