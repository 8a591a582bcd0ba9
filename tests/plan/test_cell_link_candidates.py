"""cell.toml's [[link]] candidates go to the link they name (issue 26, mutant r6-cell-link-index).

Links are numbered 1..n in cell.toml (the robot file's links), the candidates' list 0-based: link 1's points are
the first entry, link n's the last. The points are written here in mm and compared in m.
"""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.kinematics.chain import load_model
from calibrate.plan.cell import DEFAULT_RADIUS, DEFAULT_SAMPLE, read_cell, sphere


def _read(tmp_path, link: int):
    path = tmp_path / "cell.toml"
    path.write_text("noise_mm = 0.5\n\n[budget]\nframes = 1000\n\n[[link]]\n"
                    f"link = {link}\ncandidates_mm = [[10, 20, 30], [-40, 50, 60], [0, 0, 70]]\n", encoding="utf-8")
    return read_cell(path, load_model("ur5"))


@pytest.mark.parametrize("link", [1, 3, 6])
def test_the_candidates_of_link_k_are_those_of_link_k(tmp_path, link):
    cell = _read(tmp_path, link)
    assert len(cell.candidates) == 6
    np.testing.assert_allclose(cell.candidates[link - 1], [[0.01, 0.02, 0.03], [-0.04, 0.05, 0.06], [0.0, 0.0, 0.07]],
                               rtol=0, atol=1e-15)
    default = sphere(DEFAULT_SAMPLE, DEFAULT_RADIUS)
    for k, points in enumerate(cell.candidates):
        if k != link - 1:
            np.testing.assert_array_equal(points, default)
