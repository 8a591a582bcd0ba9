"""Issue 28, end to end: ``calibrate track`` on a trial that begins inside an occlusion fills every frame.

A trial of 1200 frames in which markers 1 and 3 of every finger vanish for 250 ms every second from
t = 0 (its first 15 frames without them), tracked with the hand calibrated by ``calibrate hand``; the
angles are judged against the simulator's own truth file (truth_angles.csv), not the tracker's model.
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.io.c3d import read_c3d, write_c3d
from calibrate.io.session import load_hand_session
from cli import main


def _run(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code in (0, 3), result.output   # 3: a failed status, outputs written all the same
    return result


@pytest.fixture(scope="module")
def occluded_start(tmp_path_factory):
    root = tmp_path_factory.mktemp("occluded_start")
    _run("simulate", "hand", "-o", root / "session", "--frames", 600, "--cycles", 3, "--seed", 5, "--quiet")
    _run("hand", root / "session", "-o", root / "hand", "--quiet")
    _run("simulate", "trial", root / "session", "-o", root / "trial", "--duration", 20, "--seed", 3, "--quiet")
    capture = read_c3d(root / "trial" / "trial.c3d")
    hidden = (capture.times % 1.0) < 0.25
    positions = capture.positions.copy()
    for finger in load_hand_session(root / "session").fingers:
        m1, _, m3 = finger.markers
        positions[np.ix_(hidden, [capture.labels.index(m1), capture.labels.index(m3)])] = np.nan
    write_c3d(replace(capture, positions=positions), root / "trial" / "occluded.c3d")
    _run("track", root / "hand", root / "trial" / "occluded.c3d", "-o", root / "track", "--quiet")
    return root, hidden


def test_a_trial_that_starts_occluded_gets_angles_and_stds_in_every_frame(occluded_start):
    root, hidden = occluded_start
    assert len(hidden) == 1200 and hidden[:15].all() and not hidden[15]
    rows = list(csv.reader((root / "track" / "angles.csv").open()))
    header, values = rows[0], rows[1:]
    assert len(values) == 1200 and len(header) == 1 + 5 * 8
    table = np.array([[float(cell) for cell in row] for row in values])   # an empty cell would not parse
    assert np.isfinite(table).all()
    truth_rows = list(csv.reader((root / "trial" / "truth_angles.csv").open()))
    truth = np.array([[float(cell) for cell in row] for row in truth_rows[1:]])
    for finger in ("thumb", "index", "medium", "ring", "little"):
        for joint in (2, 3, 4):
            name = f"{finger}_theta{joint}"
            ours, std = table[:15, header.index(name)], table[:15, header.index(name + "_std")]
            error = ours - truth[:15, truth_rows[0].index(name)]          # deg, the first 15 frames (occluded)
            # within 1.5 deg (seen: 0.17-0.94). The stds are the filter's given the calibration: the
            # calibration's own errors are systematic over a trial and not in them (docs/benchmarks.md,
            # tracking consistency), so error / std is not bounded here (seen up to 10 on theta4)
            assert (std > 0).all() and np.abs(error).max() < 1.5, (name, error)
        # the rest of the trial follows the truth too (a check that the columns are the ones named)
        error = table[:, header.index(f"{finger}_theta3")] - truth[:, truth_rows[0].index(f"{finger}_theta3")]
        assert math.sqrt(np.mean(error ** 2)) < 2.0, finger
