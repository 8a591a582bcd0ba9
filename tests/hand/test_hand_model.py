"""The hand model (seed Table 3.1), the default hand (Tables 3.2-3.4) and its file format."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from calibrate.errors import ModelError
from calibrate.hand.model import SEED_FINGERS, dh_matrices, load_hand, load_hand_toml
from calibrate.kinematics.geometry import matrix_from_xyz, transform_from_dh, xyz_from_matrix

REPO = Path(__file__).resolve().parents[2]

TABLE_3_2 = {"thumb": (49.13, 31.79, 24.11), "index": (45.02, 25.53, 20.47), "medium": (50.07, 29.64, 19.16),
             "ring": (48.40, 22.42, 20.92), "little": (34.20, 19.18, 16.98)}
TABLE_3_3 = {"thumb": (-11.84, 13.96, 32.24), "index": (-7.902, -30.54, 20.05), "medium": (13.76, -27.27, 21.60),
             "ring": (34.32, -18.46, 25.65), "little": (52.37, -8.864, 30.36)}
TABLE_3_4 = {"thumb": (51.20, 52.61, -176.8), "index": (9.099, 5.442, -74.36), "medium": (8.384, 3.878, -71.77),
             "ring": (10.82, 3.833, -71.16), "little": (9.462, 2.733, -69.82)}


def test_default_hand_carries_the_seed_tables():
    hand = load_hand()
    assert tuple(f.name for f in hand.fingers) == SEED_FINGERS
    for finger in hand.fingers:
        assert np.allclose(finger.lengths * 1e3, TABLE_3_2[finger.name], atol=1e-12)
        assert np.allclose(finger.base[:3, 3] * 1e3, TABLE_3_3[finger.name], atol=1e-12)
        assert np.allclose(np.degrees(xyz_from_matrix(finger.base[:3, :3])), TABLE_3_4[finger.name], atol=1e-9)


def test_the_table_3_4_reading_points_the_fingers_away_from_the_wrist():
    # u (the wrist-side dorsum marker) is at +y: every long finger's x0 (its extended direction) points to -y and
    # its abduction axis z0 stands within 20 deg of the dorsum normal z_w
    hand = load_hand()
    for finger in hand.fingers[1:]:
        assert finger.base[1, 0] < -0.9
        assert finger.base[2, 2] > math.cos(math.radians(20))


def test_xyz_angles_round_trip():
    rng = np.random.default_rng(0)
    for angles in rng.uniform(-1.4, 1.4, (20, 3)):
        assert np.allclose(xyz_from_matrix(matrix_from_xyz(angles)), angles, atol=1e-12)


def test_dh_matrices_are_table_3_1():
    rng = np.random.default_rng(1)
    lengths = np.array([0.045, 0.025, 0.02])
    angles = rng.uniform(-1, 1, (5, 4))
    matrices = dh_matrices(lengths, angles)
    for k in range(5):
        for i, (a, alpha) in enumerate(zip([0.0, *lengths], [math.pi / 2, 0, 0, 0])):
            assert np.allclose(matrices[k, i], transform_from_dh(a, alpha, 0.0, angles[k, i]), atol=1e-15)


def test_markers_follow_their_links():
    finger = load_hand().finger("index")
    angles = np.array([[0.1, 0.4, 0.7, 0.3]])
    frames = finger.frames(angles)[0]
    markers = finger.marker_positions(angles)[0]
    for m, link in enumerate((2, 3, 4)):
        assert np.allclose(frames[link, :3, :3] @ finger.markers[m] + frames[link, :3, 3], markers[m], atol=1e-15)
    # the fingertip marker is the origin of frame 4, a4 from joint 4
    assert np.isclose(np.linalg.norm(markers[2] - frames[3, :3, 3]), finger.lengths[2], atol=1e-15)


def test_hand_toml_errors_name_the_key(tmp_path):
    path = tmp_path / "hand_bad.toml"
    path.write_text("[dorsum]\nl_mm = [0, 0, 0]\nr_mm = [70, 0, 0]\nu_mm = [35, 55, 0]\n"
                    "[fingers.index]\na_mm = [45, 25, 0]\nposition_mm = [0, 0, 0]\nrpy_deg = [0, 0, 0]\n"
                    "m1_mm = [-20, -8, 0]\nm2_mm = [-12, -7, 0]\nm3_mm = [0, 0, 0]\nflexion_deg = [80, 90, 60]\n")
    with pytest.raises(ModelError, match=r"fingers.index.a_mm: 0 is out of range; expected values in \(0, 300\]"):
        load_hand_toml(path)
    path.write_text(path.read_text().replace("[45, 25, 0]", "[45, 25, 20]").replace("m1_mm = [-20, -8, 0]", "m1_mm = [-20, -8, 1]"))
    with pytest.raises(ModelError, match=r"fingers.index: m1 must have z = 0"):
        load_hand_toml(path)
    path.write_text(path.read_text().replace("flexion_deg", "flex_deg"))
    with pytest.raises(ModelError, match=r"\[fingers.index\]: expected keys"):
        load_hand_toml(path)
    with pytest.raises(ModelError, match="no hand description 'nope'"):
        load_hand("nope")


@pytest.mark.parametrize("line, replacement, message", [
    ("flexion_deg = [80.0, 95.0, 65.0]", "flexion_deg = [80.0, 0.0, 65.0]",
     r"fingers.index.flexion_deg: 0 is out of range; expected values in \(0, 180\]"),   # a sensor curve divides by it
    ("a_mm = [45.02, 25.53, 20.47]", "a_mm = [45.02, 1e300, 20.47]", r"fingers.index.a_mm: 1e\+300 is out of range"),
    ("position_mm = [-7.902, -30.54, 20.05]", "position_mm = [-7.902, -3054.0, 20.05]",
     r"fingers.index.position_mm: -3054 is out of range; expected values in \[-500, 500\]"),
    ("rpy_deg = [9.099, 5.442, -74.36]", "rpy_deg = [9.099, 5.442, -7436.0]", r"fingers.index.rpy_deg: -7436 is out"),
    ("m2_mm = [-12.5, -7.0, 0.0]", "m2_mm = [-12.5, -7.0e6, 0.0]", r"fingers.index.m2_mm: -7e\+06 is out of range"),
    ("r_mm = [70.0, 0.0, 0.0]", "r_mm = [0.0, 0.0, 0.0]", r"\[dorsum\]: l, r, u span no plane \(r 0 mm from l"),
    ("u_mm = [35.0, 55.0, 0.0]", "u_mm = [35.0, 0.0, 0.0]", r"\[dorsum\]: l, r, u span no plane \(r 70 mm from l, u 0 mm"),
    ('name = "hand_default"', "name = true", r"name: expected the hand's name \(text of at most 200 characters"),
    ('name = "hand_default"', 'name = "a\\u0000b"', r"name: expected the hand's name .*found 'a\\x00b'"),
])
def test_hand_description_values_out_of_range_are_refused_naming_the_key(tmp_path, line, replacement, message):
    """As DH tables' values are (issue 31): a hand file's numbers must be a hand's, or simulating it divides by zero
    (a flexion limit of 0) or overflows."""
    text = (REPO / "robots" / "hand_default.toml").read_text()
    assert line in text
    path = tmp_path / "hand.toml"
    path.write_text(text.replace(line, replacement, 1))
    with pytest.raises(ModelError, match=message):
        load_hand_toml(path)
    path.write_text(text)
    load_hand_toml(path)            # the shipped values are inside every range


def test_hand_json_rpy_stds_are_those_of_rotations_about_the_w_axes():
    """hand.json's finger-base rpy_std from the fit's stds of small rotations about w's axes, R -> exp(d) R (the
    fit's step): against the spread of the rpy angles of Monte Carlo rotations drawn so, within 4 %."""
    from calibrate.hand.outputs import _rotation_std_to_rpy
    from calibrate.kinematics.geometry import rotation_about

    rotation = matrix_from_xyz(np.radians([20.0, -35.0, 50.0]))
    std = np.radians([0.3, 0.1, 0.5])
    rng = np.random.default_rng(4)
    draws = rng.normal(0.0, std, (20000, 3))
    angles = np.array([xyz_from_matrix(rotation_about(d, np.linalg.norm(d)) @ rotation) for d in draws])
    spread = angles.std(axis=0)
    assert np.allclose(_rotation_std_to_rpy(rotation, std), spread, rtol=0.04)


def test_two_coincident_markers_of_a_hand_description_are_refused_naming_both(tmp_path):
    """issue 31: a hand description with two markers at one point was accepted (a simulated capture then holds one
    point under two labels). In the extended hand, frame 4 is a4 along frame 3's x, so m2 = (a4, 0, 0) in frame 3
    is the fingertip m3; a marker 0.5 mm from it is refused too, one 2 mm away is not."""
    text = (REPO / "robots" / "hand_default.toml").read_text()
    index = text[text.index("[fingers.index]"):text.index("[fingers.medium]")]
    path = tmp_path / "hand_two.toml"
    for m2, refused in (("[20.47, 0.0, 0.0]", "0 mm"), ("[20.47, 0.5, 0.0]", "0.5 mm"), ("[18.47, 0.0, 0.0]", None)):
        path.write_text(text.replace(index, index.replace("m2_mm = [-12.5, -7.0, 0.0]", f"m2_mm = {m2}")))
        if refused is None:
            assert load_hand_toml(path).finger("index").markers[1, 0] == pytest.approx(0.01847)
            continue
        with pytest.raises(ModelError) as caught:
            load_hand_toml(path)
        assert str(caught.value) == (f"{path}: fingers.index.m2_mm and fingers.index.m3_mm: the two markers lie "
                                     f"{refused} apart in the extended hand; expected markers at least 1 mm apart")
