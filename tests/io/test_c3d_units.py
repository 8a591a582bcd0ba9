"""The C3D reader's units and missing samples on synthetic files with known content (issue 11, points 1 and 10).

The files are laid out by ``tests/c3d_bytes.py`` from the C3D specification; the truth is the
array written, in the file's unit.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from c3d_bytes import c3d_bytes

from calibrate.arm.pipeline import frame_readings
from calibrate.io.c3d import read_c3d


def _read(tmp_path, data, name="units.c3d"):
    path = tmp_path / name
    path.write_bytes(data)
    return read_c3d(path)


def _points(frames=40, markers=4, seed=0, size=900.0):
    return np.random.default_rng(seed).uniform(-size, size, (frames, markers, 3))


@pytest.mark.parametrize("unit, metres", [("mm", 1e-3), ("cm", 1e-2), ("m", 1.0), ("in", 0.0254), ("inches", 0.0254),
                                          ("millimeters", 1e-3)])
def test_read_c3d_converts_each_length_unit_to_metres(tmp_path, unit, metres):
    points = _points()
    c = _read(tmp_path, c3d_bytes(points, units=unit))
    assert c.units_read == unit and not c.warnings
    np.testing.assert_allclose(c.positions, points * metres, rtol=1e-6, atol=0)  # 32-bit floats in the file


def test_read_c3d_converts_per_point_units(tmp_path):
    points = _points()
    units = ["mm", "cm", "m", "in"]
    c = _read(tmp_path, c3d_bytes(points, units=units))
    assert c.units_read == "mm,cm,m,in"
    np.testing.assert_allclose(c.positions, points * np.array([1e-3, 1e-2, 1.0, 0.0254])[None, :, None], rtol=1e-6)


def test_read_c3d_integer_storage_is_scaled(tmp_path):
    points = np.round(_points() / 0.05) * 0.05  # on the 16-bit grid of a 0.05 mm scale
    c = _read(tmp_path, c3d_bytes(points, storage="int", scale=0.05, units="mm"))
    np.testing.assert_allclose(c.positions, points * 1e-3, rtol=3e-8)  # POINT:SCALE is a 32-bit float


@pytest.mark.parametrize("size, guess, metres", [(900.0, "mm", 1e-3), (1.5, "m", 1.0)])
def test_read_c3d_guesses_an_empty_unit_from_magnitudes_with_a_warning(tmp_path, size, guess, metres):
    points = _points(size=size)
    c = _read(tmp_path, c3d_bytes(points, units=""))
    assert c.units_read == ""
    assert [w for w in c.warnings if f"POINT:UNITS is empty; guessed '{guess}'" in w]
    np.testing.assert_allclose(c.positions, points * metres, rtol=1e-6)


def test_read_c3d_reads_a_truncated_meters_as_metres_with_a_warning(tmp_path):
    points = _points(size=2.0)
    c = _read(tmp_path, c3d_bytes(points, units="mete"))
    assert any("'mete' read as metres" in w for w in c.warnings)
    np.testing.assert_allclose(c.positions, points, rtol=1e-6)


def test_read_c3d_keeps_joint_readings_in_rad_and_deg(tmp_path):
    frames = 50
    angles = np.linspace(-1.2, 2.5, frames)  # rad, one sample per frame
    analogs = np.stack([angles, np.degrees(angles), angles * 1e3])
    c = _read(tmp_path, c3d_bytes(_points(frames=frames), analogs=analogs, analog_labels=["q1", "q2", "q3"],
                                  analog_units=["rad", "deg", "mm"]))
    assert [(a.name, a.unit, a.rate) for a in c.analogs] == [("q1", "rad", 100.0), ("q2", "deg", 100.0),
                                                              ("q3", "mm", 100.0)]
    np.testing.assert_allclose(c.analogs[0].samples, angles, rtol=1e-6)
    joints = [SimpleNamespace(kind="revolute"), SimpleNamespace(kind="revolute"), SimpleNamespace(kind="prismatic")]
    session = SimpleNamespace(model=SimpleNamespace(joints=joints), joint_units="deg")
    readings = [frame_readings(session, SimpleNamespace(joint=j), c) for j in range(3)]
    np.testing.assert_allclose(readings[0], angles, rtol=1e-6)
    np.testing.assert_allclose(readings[1], angles, rtol=1e-6)   # degrees in the file, radians out
    np.testing.assert_allclose(readings[2], angles, rtol=1e-6)   # mm in the file, metres out


# --- missing samples: what the file flags, and the origin -----------------------------------------

def test_read_c3d_flagged_samples_are_missing_wherever_they_sit(tmp_path):
    points = _points(frames=30, markers=2)
    points[5, 0] = 0.0
    residuals = np.zeros((30, 2))
    residuals[[5, 9], 0] = -1.0  # frame 5 at the origin, frame 9 anywhere: both flagged
    c = _read(tmp_path, c3d_bytes(points, residuals=residuals))
    missing = np.isnan(c.positions).any(axis=2)
    assert np.flatnonzero(missing[:, 0]).tolist() == [5, 9] and not missing[:, 1].any()


def test_read_c3d_a_marker_at_the_origin_in_every_frame_is_unused(tmp_path):
    points = _points(frames=30, markers=3)
    points[:, 1] = 0.0  # how Vicon Workstation writes an unused marker
    c = _read(tmp_path, c3d_bytes(points))
    assert np.isnan(c.positions[:, 1]).all() and not np.isnan(c.positions[:, [0, 2]]).any()
    assert any("1 markers are at exactly (0, 0, 0) in every frame" in w for w in c.warnings)


def test_read_c3d_keeps_a_real_sample_at_the_origin(tmp_path):
    # a table whose home point is the tracker's origin: the marker leaves it along a circle of 200 mm
    t = np.concatenate([np.zeros(20), np.linspace(0.0, 1.5, 130)])  # twenty frames at home, then away
    path = np.stack([200.0 * (1 - np.cos(t)), 200.0 * np.sin(t), np.zeros_like(t)], axis=1)
    still = np.tile([[400.0, 300.0, 100.0]], (150, 1))
    c = _read(tmp_path, c3d_bytes(np.stack([path, still], axis=1)))
    assert not np.isnan(c.positions).any()
    np.testing.assert_array_equal(c.positions[:20, 0], 0.0)
    assert not [w for w in c.warnings if "(0, 0, 0)" in w]


def test_read_c3d_keeps_a_stop_at_the_origin_of_a_stop_by_stop_capture(tmp_path):
    # one frame per stop, 30 mm apart, the first stop at the origin (as in SScanSS's table.txt)
    stops = np.stack([np.arange(11) * 30.0, np.zeros(11), np.zeros(11)], axis=1)[:, None, :]
    c = _read(tmp_path, c3d_bytes(stops, rate=1.0))
    np.testing.assert_array_equal(c.positions[0, 0], 0.0)
    assert not np.isnan(c.positions).any()


def test_read_c3d_origin_dropouts_far_from_the_marker_are_missing(tmp_path):
    rng = np.random.default_rng(3)
    path = np.array([500.0, 300.0, 900.0]) + rng.normal(0.0, 0.5, (100, 3))  # a still marker, 0.5 mm noise
    path[[10, 11, 40]] = 0.0  # a system that writes dropouts as (0, 0, 0)
    path[90:] = 0.0           # and a dropout until the end
    c = _read(tmp_path, c3d_bytes(path[:, None, :]))
    missing = np.isnan(c.positions[:, 0]).any(axis=1)
    assert np.flatnonzero(missing).tolist() == [10, 11, 40] + list(range(90, 100))
    assert any("13 samples at exactly (0, 0, 0), far from their marker's neighbouring samples" in w for w in c.warnings)


def test_read_c3d_origin_rule_scales_with_the_marker_speed(tmp_path):
    # a fast marker (50 mm per frame) passing 40 mm from the origin: an origin sample between is real
    x = np.arange(-5, 6) * 50.0
    path = np.stack([x, np.full_like(x, 40.0), np.zeros_like(x)], axis=1)
    path[5] = 0.0
    kept = _read(tmp_path, c3d_bytes(path[:, None, :]), "fast.c3d")
    assert not np.isnan(kept.positions).any()
    slow = path.copy()
    slow[:, 0] = np.arange(-5, 6) * 0.5 + 1000.0  # the same jump from 1 m away, at 0.5 mm per frame
    slow[5] = 0.0
    dropped = _read(tmp_path, c3d_bytes(slow[:, None, :]), "slow.c3d")
    assert np.flatnonzero(np.isnan(dropped.positions[:, 0, 0])).tolist() == [5]
    assert math.isclose(dropped.positions[4, 0, 0], 0.9995, rel_tol=1e-6)


def test_inspect_shows_control_characters_of_labels_visibly(tmp_path):
    from click.testing import CliRunner

    import cli

    path = tmp_path / "labels.c3d"
    path.write_bytes(c3d_bytes(_points(frames=10, markers=2), labels=["A\x1b[2J", "B"]))
    result = CliRunner().invoke(cli.main, ["inspect", str(path)])
    assert result.exit_code == 0, result.output
    assert "\x1b" not in result.stdout and r"A\x1b[2J" in result.stdout


@pytest.mark.parametrize("storage", ["float", "integer"])
def test_read_c3d_takes_a_negative_residual_for_a_missing_sample_whatever_its_coordinates(tmp_path, storage):
    """A writer that leaves the last coordinates in an invalid sample flags it by a negative residual (C3D
    specification): read as missing, not as a position (a sample at a stale place would pull every fit)."""
    points = _points()
    residuals = np.zeros(points.shape[:2])
    residuals[5:9, 1] = -1.0
    c = _read(tmp_path, c3d_bytes(points, residuals=residuals, storage=storage))
    missing = ~np.isfinite(c.positions).all(axis=2)
    assert np.array_equal(missing, residuals < 0)
    if storage == "integer":          # scaled integers of 0.1 mm
        np.testing.assert_allclose(c.positions[~missing], points[~missing] * 1e-3, rtol=0, atol=0.06e-3)
    else:
        np.testing.assert_allclose(c.positions[~missing], points[~missing] * 1e-3, rtol=1e-6)
