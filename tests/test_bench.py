"""The benchmark scripts run (quick mode), so they cannot rot."""

from __future__ import annotations

import json

from support import load_bench


def test_accuracy_quick_prints_a_table_and_writes_json(tmp_path, capsys):
    accuracy = load_bench("accuracy")
    assert accuracy.main(["--quick", "--json", str(tmp_path / "acc.json")]) == 0
    printed = capsys.readouterr().out
    assert "bound, per sweep" in printed and "bound, session" in printed and "fused+refine" in printed
    results = json.loads((tmp_path / "acc.json").read_text())
    assert len(results) == 2 and any(title.startswith("gaps") for title in results)
    for table in results.values():
        assert set(table) == set(accuracy.METHODS) | {"bound", "session_bound"}
        assert all(value > 0 for value in table["bound"]["rms"].values())
        # the session model shares the home and the markers: its bound is below the per-sweep one
        assert table["session_bound"]["rms"]["tcp"] < table["bound"]["rms"]["tcp"]
        for name in accuracy.METHODS:
            assert table[name]["seeds"] == 2 and table[name]["ratio"]["pos"] > 0
        assert table["fused+refine"]["rms"]["pos"] < table["thesis"]["rms"]["pos"]
        # the default near its bound (two seeds only: one TCP error each, so a wide band)
        assert 0.4 < table["fused+refine"]["ratio"]["tcp"] < 1.6


def test_speed_quick_prints_stages_scaling_and_batch(tmp_path, capsys):
    speed = load_bench("speed")
    assert speed.main(["--quick", "--jobs", "2", "--json", str(tmp_path / "speed.json")]) == 0
    printed = capsys.readouterr().out
    assert "read, ezc3d in-process, warm cache (the floor: the fastest of 5)" in printed and "robots per hour" in printed
    results = json.loads((tmp_path / "speed.json").read_text())
    assert [round(r["samples"], -3) for r in results["scaling"]] == [10000, 100000]
    assert results["batch"]["robots"] == 4 and results["batch"]["robots_per_hour"] > 0
    stages = results["stages"]
    parts = [name for name in stages if name.startswith(("cleaning", "per-sweep", "closed form", "session-wide",
                                                            "residuals"))]
    assert len(parts) == 5 and all(stages[name][0] > 0 for name in parts)
    assert stages["calibration, all stages, one thread"][0] > 0
    # the stage rows partition the calibration: how well is a timing, checked and printed by bench/speed.py itself
    # (a 5 % sum failed here under load); here only that it is measured and printed
    assert results["stages_partition"] > 0 and "the stage rows sum to" in printed
    # the whole command against the compute alone is a timing of two runs (it came out 18.7 against 22.0 once, on a
    # quiet machine): measured and printed, not ordered here
    assert results["targets"]["whole_over_read"] > 0 and results["targets"]["compute_over_read"] > 0
    assert results["glove"]["frames"] == 600 and results["glove"]["seconds"] > 0


def test_starting_point_quick_compares_both_starting_points(tmp_path, capsys):
    peer = load_bench("starting_point")
    assert peer.main(["--quick", "--json", str(tmp_path / "peer.json")]) == 0
    assert "peer conv" in capsys.readouterr().out
    table = json.loads((tmp_path / "peer.json").read_text())
    assert [row["nominal_error_mm"] for row in table] == [2.0, 30.0]
    for row in table:
        assert row["seeds"] == 2 and row["ours_tcp_rms_mm"] < 0.2  # ours needs no initial guess
        # the peer (the same model started from the nominal) converges on these sessions and then
        # reaches our accuracy on the same sweeps; on static poses it is at least as good
        assert row["peer_converged"] == 1.0 and row["static_converged"] == 1.0
        assert row["peer_tcp_rms_mm"] < 1.5 * row["ours_tcp_rms_mm"]
        assert 0 < row["static_tcp_rms_mm"] < 1.5 * row["ours_tcp_rms_mm"]


def test_peer_quick_without_the_peer_prints_our_rows(tmp_path, capsys):
    """The FIGAROH peer bench in quick mode, the peer switched off (it takes seconds per fit in its own venv)."""
    peer = load_bench("peer")
    assert peer.main(["--quick", "--no-peer", "--robots", "ur10", "--json", str(tmp_path / "peer.json")]) == 0
    printed = capsys.readouterr().out
    assert "FIGAROH: not run (--no-peer)" in printed
    table = json.loads((tmp_path / "peer.json").read_text())["summary"]
    assert [row["data"] for row in table] == ["poses", "sweeps", "both"]
    assert [row["samples"] for row in table] == [100, 240, 340]  # frames: poses, 6 sweeps x 40, both
    assert all(0 < row["ours_tcp_rms_mm"] < 0.1 and "figaroh_tcp_rms_mm" not in row for row in table)


def test_hand_quick_prints_every_method_and_writes_json(tmp_path, capsys):
    hand = load_bench("hand")
    assert hand.main(["--quick", "--json", str(tmp_path / "hand.json")]) == 0
    printed = capsys.readouterr().out
    assert "default / thesis on a2-a4" in printed
    results = json.loads((tmp_path / "hand.json").read_text())
    (table,) = results.values()
    assert set(table) == set(hand.METHODS) | {"rik_bound_deg"}
    assert 0.7 < table["default"]["rik_deg"] / table["rik_bound_deg"] < 1.5  # markers-only angles at their bound
    assert table["default"]["a_mm"] < table["thesis"]["a_mm"]
    assert table["default"]["angles_deg"] < table["default"]["rik_deg"]


def test_c3d_reader_quick_prints_scaling_and_fuzzing(tmp_path, capsys):
    bench = load_bench("c3d_reader")
    assert bench.main(["--quick", "--mutants", "10", "--json", str(tmp_path / "c3d.json")]) == 0
    printed = capsys.readouterr().out
    assert "child peak MB" in printed
    results = json.loads((tmp_path / "c3d.json").read_text())
    assert [row["frames"] for row in results["scaling"]] == [1000, 10000, 70001]
    assert all(row["read_s"] < row["time_limit_s"] for row in results["scaling"])
    # the fuzzing needs the shared C3D files: with them (CI) it must have run, not been dropped silently
    if (bench.REPO.parent / "shared" / "c3d" / "SOURCES.md").is_file():
        assert results["fuzz"]["defects"] == 0 and results["fuzz"]["read"] + results["fuzz"]["refused"] == 10
    else:
        assert "fuzz" not in results and "(no fuzzing:" in printed


def test_silent_scenarios_run_and_are_judged():
    """One family of bench/silent.py on one session (its --quick takes half a minute): the drift and the scale
    bar rows carry a verdict and an error, the clean row is ok, and nothing is silent among them."""
    silent = load_bench("silent")
    rows = [row for family in ("clean", "drift", "scale bar") for row in silent.run_job(("ur5", 1, family))]
    silent.mark_silent(rows)
    assert all(row["clean_tcp_mm"] is not None for row in rows)          # each judged against its clean twin
    assert {row["method"] for row in rows} == set(silent.METHODS)
    fused = [row for row in rows if row["method"] == "fused"]
    assert all(row["status"] in ("ok", "suspect", "failed", "refused") for row in rows)
    assert all(row["status"] == "ok" for row in fused if row["clean"])
    assert not any(row["silent"] for row in fused), [row["scenario"] for row in fused if row["silent"]]


def test_mutants_are_current_and_one_is_killed_in_a_scratch_copy(capsys):
    """bench/mutants.py: every mutant's text occurs once in its file and its test files exist (a change to the code
    shows here, so the list is kept up to date); one mutant runs end to end in a scratch copy, and the working tree
    is left as it was."""
    from pathlib import Path

    mutants = load_bench("mutants")
    root = Path(mutants.REPO)
    assert len(mutants.MUTANTS) >= 30 and all(len(s) >= 30 for s in (mutants.MUTANTS_R3, mutants.MUTANTS_R4,
                                                                      mutants.MUTANTS_R5, mutants.MUTANTS_R6))
    for name, entries in (("r5", mutants.MUTANTS_R5), ("r6", mutants.MUTANTS_R6)):
        assert set(mutants.SETS[name]) == set(entries) and set(entries) <= set(mutants.ALL_MUTANTS)
    assert len({m.name for m in mutants.ALL_MUTANTS}) == len(mutants.ALL_MUTANTS)
    for m in mutants.ALL_MUTANTS:
        assert (root / m.file).read_text(encoding="utf-8").count(m.old) == 1, m.name
        assert m.old != m.new and all((root / test).is_file() for test in m.tests), m.name
    before = (root / "calibrate/estimation/circle.py").read_text(encoding="utf-8")
    assert mutants.main(["--only", "kasa-centre"]) == 0
    printed = capsys.readouterr().out
    assert "kasa-centre" in printed and "killed" in printed and "1 killed of 1 (100 %)" in printed
    assert (root / "calibrate/estimation/circle.py").read_text(encoding="utf-8") == before


def test_mutants_judge_a_kill_against_the_unmutated_run_and_a_second_failure(tmp_path):
    """bench/mutants.py's verdicts on a toy copy: a mutant that breaks a test is killed; a test failing unmutated is
    "baseline fails", not a kill; a test that fails once only (a flake) is no kill; an entry changing nothing is an
    error; the file is restored after each."""
    import os

    mutants = load_bench("mutants")
    (tmp_path / "m.py").write_text("X = 1\n")
    (tmp_path / "test_value.py").write_text("from m import X\n\ndef test_x():\n    assert X == 1\n")
    (tmp_path / "test_broken.py").write_text("def test_broken():\n    assert False\n")
    (tmp_path / "test_flaky.py").write_text(          # fails on its second run only: the first mutated one
        "from pathlib import Path\n\ndef test_flaky():\n    runs = Path(__file__).with_name('runs')\n"
        "    count = int(runs.read_text()) + 1 if runs.exists() else 1\n    runs.write_text(str(count))\n"
        "    assert count != 2\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path), PYTHONDONTWRITEBYTECODE="1")
    baselines = {}

    def outcome(new, test):
        return mutants.run(mutants.Mutant("toy", "m.py", "X = 1", new, (test,), "toy"), tmp_path, env, 60.0,
                           baselines)[0]

    assert outcome("X = 2", "test_value.py") == "killed"
    assert outcome("X = 2", "test_broken.py") == "baseline fails"
    assert outcome("X = 2", "test_flaky.py") == "survived"
    assert outcome("X = 1", "test_value.py") == "error"
    assert outcome("X = (", "test_value.py") == "error"          # no Python: the entry is wrong, nothing is killed
    assert (tmp_path / "m.py").read_text() == "X = 1\n"


def test_hand_bound_prints_the_worst_error_against_the_precision_at_the_truth(capsys):
    """One short session: the errors are of the size the linearised precision at the truth says (a wrong
    scaling of the bound, e.g. not dividing by the noise factor, puts the ratio a thousandfold off)."""
    hand_bound = load_bench("hand_bound")
    rows = hand_bound.run([0], "together", 600, 0.3e-3)
    assert len(rows) == 1
    row = rows[0]
    assert 0.3 < row["z_rms"] < 2.5, row
    assert 0.5 < row["stated_over_bound"] < 1.5, row
    assert row["bound_worst_median_mm"] < row["bound_worst_p90_mm"]
    assert row["bound_worst_median_mm"] > 2 * row["bound_mm"]        # the worst of 15 is beyond two stds


def test_plan_bench_prints_predicted_against_achieved(capsys):
    plan = load_bench("plan")
    assert plan.main(["--seeds", "1", "--robots", "ur5"]) == 0
    printed = capsys.readouterr().out
    row = next(line for line in printed.splitlines() if line.startswith("ur5"))
    seconds, evaluations, predicted, achieved, ratio, naive, factor = (float(v) for v in row.split()[1:])
    assert evaluations > 0 and 0 < predicted <= naive and factor >= 1.0
    assert 0.3 < ratio < 2.5                     # one seed: one TCP error, a wide band (bench/plan.py runs 10)
