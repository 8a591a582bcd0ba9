"""bench/hand.py --independent (quick: one 600-frame session), its --methods, and bench/hand_speed.py run, so they cannot rot."""

from __future__ import annotations

import json

import pytest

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


def test_hand_speed_bench_prints_every_stage_and_the_whole_command(tmp_path, capsys):
    """bench/hand_speed.py on a short session: every row of its table, each stage's wall and CPU time
    positive and the stages within the whole calibration (no time is asserted against a target)."""
    bench = load_bench("hand_speed")
    assert bench.main(["--seeds", "0", "--repeat", "1", "--frames", "300", "--json", str(tmp_path / "speed.json")]) == 0
    printed = capsys.readouterr().out
    assert "whole command" in printed and "load" in printed
    assert sum(line.startswith("| ") and not line.startswith("| stage") for line in printed.splitlines()) == 10
    (name, table), = json.loads((tmp_path / "speed.json").read_text()).items()
    assert name == "seed 0" and table["frames"] == 300
    stages = [value for key, value in table.items() if key.split(" ")[0] in ("BLAS", "read", "finger", "whole-hand")]
    assert len(stages) == 4 and all(wall > 0 and cpu >= 0 for wall, cpu in stages)
    whole_calibration = table["calibrate_hand, all stages"]
    assert sum(wall for wall, _ in stages) == pytest.approx(whole_calibration[0], rel=1e-6)


def test_hand_bench_runs_only_the_methods_asked_for(tmp_path, capsys):
    """--methods: the quick table holds those methods alone; without 'default' it is refused (exit 2)."""
    bench = load_bench("hand")
    assert bench.main(["--quick", "--methods", "default", "--json", str(tmp_path / "hand.json")]) == 0
    assert "default / thesis" not in capsys.readouterr().out
    (table,) = json.loads((tmp_path / "hand.json").read_text()).values()
    assert set(table) == {"default", "rik_bound_deg"}
    with pytest.raises(SystemExit) as refused:
        bench.main(["--quick", "--methods", "thesis"])
    assert refused.value.code == 2 and "'default' must be among them" in capsys.readouterr().err
