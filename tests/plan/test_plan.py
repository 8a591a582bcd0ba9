"""calibrate plan (issue 25): the prediction is the session bound, greedy against exhaustive, the plan's accuracy
measured on simulated sessions of it, and the cell's refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.kinematics.chain import load_model
from calibrate.plan import optimise
from calibrate.plan.cell import Cell, sphere
from calibrate.plan.outputs import read_plan, simulate_plan
from calibrate.plan.predict import REFERENCE_FRAMES, Plan, geometry, predict, with_placement
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm
from calibrate.simulate.bounds import session_model_bound
from cli import main

THREE_R = """name = "three_r"
length_unit = "m"
angle_unit = "deg"
home = [0.0, 30.0, -40.0]
[[joint]]
name = "j1"
type = "revolute"
a = 0.05
alpha = 90.0
d = 0.3
theta = 0.0
limits = [-170.0, 170.0]
[[joint]]
name = "j2"
type = "revolute"
a = 0.35
alpha = 0.0
d = 0.0
theta = 0.0
limits = [-90.0, 120.0]
[[joint]]
name = "j3"
type = "revolute"
a = 0.0
alpha = 90.0
d = 0.0
theta = 90.0
limits = [-150.0, 150.0]
[tool]
point = [0.0, 0.0, 0.25]
"""


@pytest.mark.parametrize("robot,readings", [("ur5", False), ("stanford_arm", True)])
def test_prediction_is_the_session_bound(robot, readings):
    """A plan with the simulator's own markers, sweeps and frames predicts what session_model_bound gives for the
    simulated session (no placement error: the truth is the nominal), per parameter and at the TCP."""
    nominal = load_model(robot)
    sim = simulate_arm(nominal, np.random.default_rng(3), robot=robot,
                       options=ArmSimulationOptions(frames=REFERENCE_FRAMES, placement_translation=0.0,
                                                    placement_rotation=0.0, readings=readings))
    q = sim.true_chain.random_configurations(30, np.random.default_rng(4))
    bound = session_model_bound(sim, 0.5e-3, q, readings=readings)
    geo = geometry(nominal, sim.home, nominal.limits)
    plan = Plan(ends=tuple(sim.sweep_ends), frames=(REFERENCE_FRAMES,) * nominal.n_joints,
                markers=tuple((label, link, tuple(sim.marker_points[label])) for label, link in sim.marker_links.items()
                              if label != "TCP"))
    prediction = predict(with_placement(geo, plan, readings), plan, 0.5e-3, q, readings)
    assert prediction.tcp_rms_std == pytest.approx(bound.tcp_rms_std, rel=1e-6)
    # DH parameter names and stds: the simulator's rows are Hayati where the nominal's are DH at zero error, so
    # compare the parameters both call identified
    pairs = [(p[key], b[key]) for p, b in zip(prediction.row_std, bound.row_std) for key in p
             if p[key] is not None and b[key] is not None]
    assert len(pairs) >= 15
    assert max(abs(x - y) / y for x, y in pairs) < 0.05
    # twice the frames of every sweep: the information doubles, the stds shrink by sqrt(2) (what the scaling assumes)
    double = predict(with_placement(geo, plan, readings), Plan(plan.ends, tuple(2 * f for f in plan.frames), plan.markers),
                     0.5e-3, q, readings)
    assert double.tcp_rms_std == pytest.approx(prediction.tcp_rms_std / math.sqrt(2), rel=1e-9)


def _three_r(tmp_path):
    path = tmp_path / "three_r.toml"
    path.write_text(THREE_R, encoding="utf-8")
    return load_model(str(path))


def test_greedy_against_exhaustive_on_a_three_joint_robot(tmp_path):
    """Two of three candidates per link and a range fraction per joint: greedy exchange from the naive plan reaches
    the exhaustive optimum's criterion within 2 %, with fewer evaluations."""
    nominal = _three_r(tmp_path)
    rng = np.random.default_rng(7)
    candidates = tuple(rng.uniform(-0.12, 0.12, (3, 3)) for _ in range(3))
    # a field of view that cuts the far end of the sweeps: the full range is not always best
    cell = Cell(noise=0.5e-3, readings=False, markers_per_link=2, max_sweep=math.radians(170), home=nominal.home,
                ranges=nominal.limits, frames=600, rate=100.0, field_of_view=(np.array([-0.2, -0.5, -0.5]), np.array([0.6, 0.5, 1.0])),
                candidates=candidates, working=nominal.random_configurations(40, np.random.default_rng(8)))
    geo = geometry(nominal, cell.home, cell.ranges, cell.field_of_view)
    search = optimise.search_for(geo, [np.array([geo.to_link_dh(k + 1, p) for p in c]) for k, c in enumerate(candidates)], cell)
    best, optimum, exhaustive_count = optimise.exhaustive(search)
    choice, found, greedy_count = optimise.greedy(search, move_frames=False)
    naive = optimise.Evaluator(search)(optimise.naive_choice(search))
    assert math.isfinite(optimum.tcp_rms_std) and optimum.tcp_rms_std <= found.tcp_rms_std <= naive.tcp_rms_std
    assert found.tcp_rms_std <= 1.02 * optimum.tcp_rms_std, (found.tcp_rms_std / optimum.tcp_rms_std, best, choice)
    assert greedy_count < exhaustive_count


def _cell(tmp_path, text):
    path = tmp_path / "cell.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


BASE = "noise_mm = 0.5\nmarkers_per_link = 3\n[budget]\nframes = {frames}\n[working]\ncount = 30\n"


def test_plan_then_simulate_then_calibrate_reaches_the_prediction(tmp_path):
    """The plan's predicted TCP std against the RMS TCP error of calibrate arm on simulated sessions of the plan
    (4 seeds, 30 working poses; bench/plan.py runs 10 seeds on four robots). The RMS of 4 seeds scatters by about
    20 % (about a dozen effective degrees of freedom), so the band is [0.6, 1.5]."""
    from calibrate.arm.pipeline import ArmOptions, calibrate_arm
    from calibrate.io.session import load_arm_session

    runner = CliRunner()
    cell = _cell(tmp_path, BASE.format(frames=900))
    result = runner.invoke(main, ["plan", "ur5", "--cell", cell, "-o", str(tmp_path / "plan")])
    assert result.exit_code == 0, result.output
    document = json.loads((tmp_path / "plan" / "plan.json").read_text())
    assert sum(s["frames"] for s in document["sweeps"]) <= 900
    assert document["naive"]["factor"] >= 1.0
    predicted = document["predicted"]["tcp_rms_std_mm"] * 1e-3
    nominal = load_model("ur5")
    working = nominal.random_configurations(30, np.random.default_rng(99))
    squares = []
    for seed in range(4):
        out = tmp_path / f"sim{seed}"
        result = runner.invoke(main, ["simulate", "arm", "ur5", "--plan", str(tmp_path / "plan"), "-o", str(out),
                                      "--seed", str(seed), "--quiet"])
        assert result.exit_code == 0, result.output
        truth = json.loads((out / "truth.json").read_text())
        assert {m["label"] for m in document["markers"]} | {"TCP"} == set(truth["markers"])
        calibration = calibrate_arm(load_arm_session(out), ArmOptions())
        sim = simulate_plan(read_plan(tmp_path / "plan"), nominal, "ur5", seed)
        true_tcp = (sim.base @ sim.true_chain.tool_pose(working))[:, :3, 3]
        squares.append(((calibration.tool_positions(working) - true_tcp) ** 2).sum(axis=1).mean())
    achieved = math.sqrt(np.mean(squares))
    assert 0.6 < achieved / predicted < 1.5, (achieved, predicted)


def test_bad_cells_are_refused_with_the_key(tmp_path):
    runner = CliRunner()
    outside = _cell(tmp_path, "ranges = [[-400, 0], [-90, 90], [-90, 90], [-90, 90], [-90, 90], [-90, 90]]\n"
                    + BASE.format(frames=900))
    result = runner.invoke(main, ["plan", "ur5", "--cell", outside, "-o", str(tmp_path / "a")])
    assert result.exit_code == 1 and "ranges[0]" in result.output and "limits of joint 1" in result.output
    far = _cell(tmp_path, BASE.format(frames=900) + "[[link]]\nlink = 2\ncandidates_mm = [[0, 0, 100], [2500, 0, 0]]\n")
    result = runner.invoke(main, ["plan", "ur5", "--cell", far, "-o", str(tmp_path / "b")])
    assert result.exit_code == 1 and "link[0].candidates_mm" in result.output and "2000 mm" in result.output
    small = _cell(tmp_path, BASE.format(frames=70))
    result = runner.invoke(main, ["plan", "ur5", "--cell", small, "-o", str(tmp_path / "c")])
    assert result.exit_code == 1 and "undetermined" in result.output and "alpha4" in result.output, result.output
    assert not (tmp_path / "c").exists() and not (tmp_path / "a").exists()
    unknown = _cell(tmp_path, BASE.format(frames=900) + "poses = 3\n")
    result = runner.invoke(main, ["plan", "ur5", "--cell", unknown, "-o", str(tmp_path / "d")])
    assert result.exit_code == 1 and "poses" in result.output


def test_sphere_candidates_are_on_the_sphere():
    points = sphere(12, 0.15)
    assert np.allclose(np.linalg.norm(points, axis=1), 0.15, atol=1e-12)
    assert np.linalg.norm(points.mean(axis=0)) < 0.02


def test_a_field_of_view_hides_samples_in_the_simulation_as_in_the_prediction(tmp_path):
    """A plan with a field of view: its simulation loses exactly the samples outside the box, and the session bound of
    that simulated session (no placement error) is the plan's prediction."""
    from calibrate.plan.cell import read_cell
    from calibrate.plan.outputs import plan_document
    from calibrate.plan.pipeline import PlanResult

    nominal = load_model("ur5")
    cell = read_cell(_cell(tmp_path, BASE.format(frames=6 * REFERENCE_FRAMES)
                           + "[field_of_view]\nmin = [-1200, -1200, -300]\nmax = [1200, 300, 1500]\n"), nominal)
    geo = geometry(nominal, cell.home, cell.ranges, cell.field_of_view)
    search = optimise.search_for(geo, [np.array([geo.to_link_dh(k + 1, p) for p in c]) for k, c in enumerate(cell.candidates)],
                                 cell)
    choice = optimise.naive_choice(search)       # every sweep at the reference frames: the bound's are the prediction's
    plan = optimise.plan_of(search, choice)
    assert plan.frames == (REFERENCE_FRAMES,) * 6
    prediction = optimise.Evaluator(search)(choice)
    result = PlanResult(robot="ur5", cell=cell, geo=geo, plan=plan, prediction=prediction, naive=plan,
                        naive_prediction=prediction, evaluations=1, seconds=0.0)
    document = plan_document(result)
    sim = simulate_plan(document, nominal, "ur5", 5, ArmSimulationOptions(placement_translation=0.0, placement_rotation=0.0))
    hidden = 0
    for j in range(6):
        capture = sim.captures[sim.sweep_file(j)]
        true = sim.true_marker_positions(sim.sweep_readings(j))
        low, high = np.array([-1.2, -1.2, -0.3]), np.array([1.2, 0.3, 1.5])
        margin = np.stack([np.minimum(true[label] - low, high - true[label]).min(axis=1) for label in capture.labels], axis=1)
        seen = np.isfinite(capture.positions).all(axis=2)
        assert seen[margin > 5e-3].all() and not seen[margin < -5e-3].any()     # 10 sigma of the noise either side
        hidden += int((~seen).sum())
    assert hidden > 0
    bound = session_model_bound(sim, cell.noise, cell.working)
    assert prediction.tcp_rms_std == pytest.approx(bound.tcp_rms_std, rel=1e-6)


def test_a_sweep_from_its_own_start_is_simulated_written_and_read_back(tmp_path):
    """ArmSimulationOptions.sweep_starts (a plan's whole-range sweeps): the first frame at the start, the last at
    the end, the other joints at home; session.toml declares the start; truth.json records it."""
    from calibrate.io.session import load_arm_session
    from calibrate.simulate.arm import write_arm_session

    nominal = load_model("panda")
    home = nominal.home if nominal.home is not None else nominal.limits.mean(axis=1)
    starts = tuple(home - 0.3)
    ends = home + 0.5
    sim = simulate_arm(nominal, np.random.default_rng(1), robot="panda", home=home, sweep_ends=ends,
                       options=ArmSimulationOptions(frames=30, sweep_starts=starts, sweep_frames=(30, 25, 20, 30, 30, 30, 40)))
    for j in range(7):
        q = sim.sweep_readings(j)
        assert len(q) == (30, 25, 20, 30, 30, 30, 40)[j]
        assert q[0, j] == pytest.approx(starts[j], abs=1e-12) and q[-1, j] == pytest.approx(ends[j], abs=1e-12)
        assert np.allclose(np.delete(q, j, axis=1), np.delete(home, j), atol=0)
    write_arm_session(sim, tmp_path / "s")
    session = load_arm_session(tmp_path / "s")
    assert [s.start for s in session.sweeps] == pytest.approx(list(starts), abs=1e-9)
    assert json.loads((tmp_path / "s" / "truth.json").read_text())["sweep_starts"] == pytest.approx(list(starts))
