"""Choosing a plan's static poses (issue 25): forward selection and exchange against the exhaustive optimum on a
small case, the cell's pose budget, and the plan's poses against random ones at the same count."""

from __future__ import annotations

import itertools
import math

import numpy as np

from calibrate.kinematics.chain import load_model
from calibrate.plan import optimise
from calibrate.plan.cell import Cell, read_cell, sphere
from calibrate.plan.pipeline import make_plan
from calibrate.plan.poses import candidate_informations, criterion_for, exhaustive_poses, select_poses
from calibrate.plan.predict import geometry, sweep_information, sweeps_information
from test_plan import _three_r


def _criterion(geo, search, choice, candidates):
    plan = optimise.plan_of(search, choice)
    labels, links, local = plan.labelled(geo)
    infos = [sweep_information(geo, j, plan.ends[j], links, local, False, plan.start(geo, j)) for j in range(geo.n)]
    criterion = criterion_for(geo, sweeps_information(infos, choice.frames), labels, search.sigma, search.weight)
    return criterion, candidate_informations(geo, candidates, links, local)


def test_greedy_poses_reach_the_exhaustive_optimum_on_a_three_joint_robot(tmp_path):
    """14 random candidates, 4 poses (1001 subsets) added to short sweeps of a 3R arm: forward selection and exchange
    reach the exhaustive optimum within 2 %, with fewer evaluations, and beat the mean random subset."""
    nominal = _three_r(tmp_path)
    cell = Cell(noise=0.5e-3, readings=False, markers_per_link=2, max_sweep=math.radians(170), home=nominal.home,
                ranges=nominal.limits, frames=120, rate=100.0, field_of_view=None,
                candidates=tuple(sphere(6, 0.1) for _ in range(3)),
                working=nominal.random_configurations(40, np.random.default_rng(8)))
    geo = geometry(nominal, cell.home, cell.ranges)
    search = optimise.search_for(geo, [np.array([geo.to_link_dh(k + 1, p) for p in c]) for k, c in enumerate(cell.candidates)],
                                 cell)
    candidates = nominal.random_configurations(14, np.random.default_rng(3))
    criterion, infos = _criterion(geo, search, optimise.naive_choice(search), candidates)
    _, optimum, exhaustive_count = exhaustive_poses(criterion, infos, 4)
    chosen, found, greedy_count = select_poses(criterion, infos, 4)
    assert len(set(chosen)) == 4 and math.isfinite(optimum)
    assert optimum <= found <= 1.02 * optimum, found / optimum
    assert greedy_count < exhaustive_count
    random = [criterion(infos[list(s)].sum(axis=0)) for s in itertools.combinations(range(14), 4)]
    assert found < np.mean(random)
    assert criterion(np.zeros_like(criterion.base)) > np.max(random)     # any 4 poses help the short sweeps


def _cell(tmp_path, text):
    path = tmp_path / "cell.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_pose_budget_and_candidates_are_read_in_si(tmp_path):
    nominal = load_model("ur5")
    base = "[budget]\nframes = 600\n"
    assert read_cell(_cell(tmp_path, base), nominal).poses == 0
    cell = read_cell(_cell(tmp_path, base + "poses = 5\n[poses]\ncandidates = 40\n"), nominal)
    assert cell.poses == 5 and cell.pose_candidates.shape == (40, 6)
    assert ((cell.pose_candidates >= cell.ranges[:, 0]) & (cell.pose_candidates <= cell.ranges[:, 1])).all()
    default = read_cell(_cell(tmp_path, base + "poses = 5\n"), nominal)
    assert default.pose_candidates.shape == (200, 6)
    # the working poses are drawn before the candidates: a pose budget leaves them as they were
    assert np.array_equal(default.working, read_cell(_cell(tmp_path, base), nominal).working)
    given = read_cell(_cell(tmp_path, base + "poses = 1\n[poses]\ncandidates = [[0, -90, 90, 0, 45, 0], [10, 0, 0, 0, 0, 0]]\n"),
                      nominal)
    assert np.allclose(given.pose_candidates[0], np.radians([0, -90, 90, 0, 45, 0]), atol=1e-15)


def test_the_plans_poses_beat_random_ones_and_the_sweeps_alone(tmp_path):
    """make_plan with 10 poses from 60 candidates: its prediction below the sweeps alone's and below the same
    sweeps with 10 random candidates (the naive plan's poses)."""
    nominal = load_model("ur5")
    cell = read_cell(_cell(tmp_path, "noise_mm = 0.5\n[budget]\nframes = 240\nposes = 10\n[poses]\ncandidates = 60\n"
                                     "[working]\ncount = 20\n"), nominal)
    result = make_plan("ur5", nominal, cell)
    assert len(result.plan.poses) == 10 and len(result.naive.poses) == 10
    assert all(any(np.allclose(q, c, atol=0) for c in cell.pose_candidates) for q in result.plan.poses)
    assert result.prediction.tcp_rms_std < 0.9 * result.without_poses.tcp_rms_std
    assert result.prediction.tcp_rms_std < result.naive_prediction.tcp_rms_std


def test_bad_pose_budgets_are_refused_with_the_key(tmp_path):
    """One line naming cell.toml and the key, exit 1, nothing written."""
    from click.testing import CliRunner

    from cli import main

    base = "noise_mm = 0.5\n[working]\ncount = 10\n[budget]\nframes = 600\n"
    cases = {
        "unknown [poses] key": (base + "poses = 3\n[poses]\ncandidate = 10\n", "poses.candidate", "one of candidates"),
        "unknown [budget] key": (base + "pose = 3\n", "budget.pose", "one of frames, poses, rate_hz, seconds"),
        "negative": (base + "poses = -1\n", "budget.poses", "an integer in [0, 5000]"),
        "not an integer": (base + "poses = 2.5\n", "budget.poses", "an integer"),
        "more than the candidates": (base + "poses = 300\n", "budget.poses", "at most the 200 poses.candidates"),
        "huge": (base + "poses = 1000000000\n", "budget.poses", "an integer in [0, 5000]"),
        "huge candidates": (base + "poses = 3\n[poses]\ncandidates = 100000\n", "poses.candidates", "[1, 5000]"),
        "no candidates": (base + "poses = 3\n[poses]\ncandidates = 0\n", "poses.candidates", "[1, 5000]"),
        "outside the limits": (base + "poses = 1\n[poses]\ncandidates = [[0, 0, 0, 0, 0, 0], [0, 0, 0, 400, 0, 0]]\n",
                               "poses.candidates[1]", "within the cell's ranges"),
        "outside the ranges": ("ranges = [[-90, 90], [-90, 90], [-90, 90], [-90, 90], [-90, 90], [-90, 90]]\n" + base
                               + "poses = 1\n[poses]\ncandidates = [[100, 0, 0, 0, 0, 0]]\n", "poses.candidates[0]",
                               "within the cell's ranges"),
        "a table expected": ("poses = 3\n" + base, "poses", "a [poses] table"),
    }
    runner = CliRunner()
    for name, (text, key, expected) in cases.items():
        path = _cell(tmp_path, text)
        out = tmp_path / "out"
        result = runner.invoke(main, ["plan", "ur5", "--cell", str(path), "-o", str(out)])
        assert result.exit_code == 1, (name, result.output)
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and str(path) in lines[0] and f"{key}:" in lines[0] and expected in lines[0], (name, lines)
        assert not out.exists(), name


def test_candidates_hiding_the_tcp_from_the_field_of_view_are_not_chosen(tmp_path):
    """With a field of view, only candidates showing the TCP inside it are kept; fewer than the budget's poses is
    refused naming budget.poses (exit 1, nothing written), enough of them are chosen among the visible only."""
    from click.testing import CliRunner

    from calibrate.plan.pipeline import visible_candidates
    from cli import main

    nominal = load_model("ur5")
    box = "[field_of_view]\nmin = [-1200, -1200, -300]\nmax = [1200, 300, 1500]\n"
    text = "noise_mm = 0.5\n[working]\ncount = 10\n[budget]\nframes = 240\nposes = {poses}\n[poses]\ncandidates = 60\n" + box
    cell = read_cell(_cell(tmp_path, text.format(poses=5)), nominal)
    geo = geometry(nominal, cell.home, cell.ranges, cell.field_of_view)
    visible = visible_candidates(geo, cell.pose_candidates)
    tcp = geo.chain.tool_pose(cell.pose_candidates)[:, :3, 3]
    inside = ((tcp >= [-1.2, -1.2, -0.3]) & (tcp <= [1.2, 0.3, 1.5])).all(axis=1)
    assert 0 < inside.sum() < 60 and np.array_equal(visible, cell.pose_candidates[inside])
    result = make_plan("ur5", nominal, cell)
    assert all(any(np.array_equal(q, v) for v in visible) for q in np.array(result.plan.poses))
    path = _cell(tmp_path, text.format(poses=int(inside.sum()) + 1))
    out = CliRunner().invoke(main, ["plan", "ur5", "--cell", str(path), "-o", str(tmp_path / "out")])
    assert out.exit_code == 1 and "budget.poses" in out.output and "field of view" in out.output, out.output
    assert not (tmp_path / "out").exists()
