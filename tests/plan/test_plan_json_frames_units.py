"""plan.json and markers.csv give each chosen marker where the cell offered it: in the robot file's link frame;
plan.json's predicted stds are in its units (mm for a and d, deg for the angles).

The cell's candidates are points of the robot file's link frames (mm); the plan chooses among them. So every
marker the plan writes is one of its link's candidates, exactly, in plan.json and in markers.csv. The UR5's
link frames differ from the DH frames the prediction works in, so a position left in (or mapped twice into)
the DH frame is no candidate.
"""

from __future__ import annotations

import csv

import numpy as np

from calibrate.kinematics.chain import load_model
from calibrate.plan import optimise
from calibrate.plan.cell import read_cell
from calibrate.plan.outputs import plan_document, write_plan
from calibrate.plan.pipeline import PlanResult
from calibrate.plan.predict import geometry

CELL = ("noise_mm = 0.5\nmarkers_per_link = 2\n[budget]\nframes = 240\n[working]\ncount = 10\n"
        "[[link]]\nlink = 3\ncandidates_mm = [[100, 0, 50], [0, 120, 30], [-80, 40, 0]]\n")


def _result(tmp_path):
    nominal = load_model("ur5")
    (tmp_path / "cell.toml").write_text(CELL, encoding="utf-8")
    cell = read_cell(tmp_path / "cell.toml", nominal)
    geo = geometry(nominal, cell.home, cell.ranges)
    assert max(np.abs(geo.to_dh[k] - np.eye(4)).max() for k in range(1, 7)) > 0.01   # the frames differ
    search = optimise.search_for(geo, [np.array([geo.to_link_dh(k + 1, p) for p in c]) for k, c in enumerate(cell.candidates)],
                                 cell)
    choice = optimise.naive_choice(search)
    plan = optimise.plan_of(search, choice)
    prediction = optimise.Evaluator(search)(choice)
    result = PlanResult(robot="ur5", cell=cell, geo=geo, plan=plan, prediction=prediction, naive=plan,
                        naive_prediction=prediction, evaluations=1, seconds=0.0)
    return cell, result, prediction


def test_the_plans_markers_are_the_cells_candidates_in_the_robot_files_frames(tmp_path):
    cell, result, _ = _result(tmp_path)
    document = plan_document(result)
    assert len(document["markers"]) == 12
    for marker in document["markers"]:
        offered = cell.candidates[marker["link"] - 1] * 1e3
        distance = np.linalg.norm(offered - np.array(marker["position_mm"]), axis=1).min()
        assert distance < 1e-9, (marker, distance)
    write_plan(result, tmp_path / "plan")
    with open(tmp_path / "plan" / "markers.csv", encoding="utf-8", newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row["label"] != "TCP"]
    assert len(rows) == 12
    for row in rows:
        offered = cell.candidates[int(row["link"]) - 1] * 1e3
        written = np.array([float(row[key]) for key in ("x_mm", "y_mm", "z_mm")])
        assert np.linalg.norm(offered - written, axis=1).min() < 1e-3, row       # written to 0.001 mm a coordinate


def test_the_predicted_stds_are_in_mm_and_deg(tmp_path):
    _, result, prediction = _result(tmp_path)
    table = plan_document(result)["predicted"]["dh_std"]
    compared = 0
    for row, written in zip(prediction.row_std, table):
        for key, value in row.items():
            if value is None:
                assert written[key] is None
                continue
            expected = value * 1e3 if key in ("a", "d") else np.degrees(value)
            assert abs(written[key] - expected) <= 1e-12 * abs(expected), (key, written[key], expected)
            compared += key == "d"
    assert compared >= 2
