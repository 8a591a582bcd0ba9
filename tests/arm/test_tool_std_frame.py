"""The tool point's standard deviation is given in frame n, the frame its position is given in.

One simulated Melfa RV-2A session calibrated twice, with two nominal tables that describe the same robot and
differ only in frame n: the second turns it by 90 deg about x (its last row's alpha 90 deg, a gauge the data
cannot fix). The tool point and its std in the second frame are then those of the first turned: y and z
exchanged, z negated for the point. The RV-2A's own last row turns frame n by nothing, so a std left in the
last link's frame would pass there; the turned frame shows it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calibrate.arm.pipeline import calibrate_arm
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def test_the_tool_std_turns_with_frame_n(tmp_path):
    text = (ROBOTS / "melfa_rv2a.toml").read_text(encoding="utf-8")
    head, last = text.split('name = "j6"')
    assert "alpha = 0.0" in last
    turned = tmp_path / "melfa_rv2a_turned.toml"
    turned.write_text(head + 'name = "j6"' + last.replace("alpha = 0.0", "alpha = 90.0", 1), encoding="utf-8")
    nominal = load_model("melfa_rv2a")
    sim = simulate_arm(nominal, np.random.default_rng(3), robot="melfa_rv2a", seed=3,
                       options=ArmSimulationOptions(markers_per_link=1, noise=0.5e-3, frames=150))
    write_arm_session(sim, tmp_path / "session")
    session = load_arm_session(tmp_path / "session")
    plain = calibrate_arm(session, captures=sim.captures, nominal=nominal)
    other = calibrate_arm(session, captures=sim.captures, nominal=load_model(str(turned)))
    assert plain.tool_std is not None and other.tool_std is not None
    # the case can show the frame: the std along y and along z of frame n differ
    assert abs(plain.tool_std[1] - plain.tool_std[2]) > 0.2 * plain.tool_std.max()
    x, y, z = plain.tool_point
    assert np.allclose(other.tool_point, [x, z, -y], atol=1e-9)
    assert np.allclose(other.tool_std, plain.tool_std[[0, 2, 1]], rtol=1e-6, atol=1e-12)
