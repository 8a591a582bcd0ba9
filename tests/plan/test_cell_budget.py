"""cell.toml's budget: frames as given, or seconds at rate_hz (30 s at 100 Hz is 3000 frames)."""

from __future__ import annotations

from calibrate.kinematics.chain import load_model
from calibrate.plan.cell import read_cell


def _read(tmp_path, budget):
    path = tmp_path / "cell.toml"
    path.write_text(f"noise_mm = 0.5\n\n[budget]\n{budget}\n", encoding="utf-8")
    return read_cell(path, load_model("ur5"))


def test_a_budget_in_seconds_is_that_many_seconds_of_frames_at_the_rate(tmp_path):
    cell = _read(tmp_path, "seconds = 30\nrate_hz = 100")
    assert (cell.frames, cell.rate) == (3000, 100.0)
    assert _read(tmp_path, "seconds = 2.5\nrate_hz = 240").frames == 600
    assert _read(tmp_path, "seconds = 12").frames == 1200            # the default rate, 100 Hz


def test_a_budget_in_frames_is_taken_as_given(tmp_path):
    cell = _read(tmp_path, "frames = 1234\nrate_hz = 50")
    assert (cell.frames, cell.rate) == (1234, 50.0)
