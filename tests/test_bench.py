"""The benchmark scripts run (quick mode), so they cannot rot."""

from __future__ import annotations

import importlib.util
import json

from conftest import REPO


def _load(name):
    spec = importlib.util.spec_from_file_location(name, REPO / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_accuracy_quick_prints_a_table_and_writes_json(tmp_path, capsys):
    accuracy = _load("accuracy")
    assert accuracy.main(["--quick", "--json", str(tmp_path / "acc.json")]) == 0
    printed = capsys.readouterr().out
    assert "fused+refine" in printed and "TCP RMS mm" in printed
    results = json.loads((tmp_path / "acc.json").read_text())
    for table in results.values():
        assert set(table) == {"thesis", "fused", "fused+refine"}
        assert all(row["rms_tcp_mm"] > 0 and row["seeds"] == 2 for row in table.values())
        assert table["fused+refine"]["rms_tcp_mm"] < table["thesis"]["rms_tcp_mm"]
