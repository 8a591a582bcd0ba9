"""What a hand calibration leaves unloaded: scipy (the default circle fits do not call it, and the BLAS
limit does not import it for them) and yourdfpy with trimesh (hand.urdf is written with the standard
library). Each cost the command a fifth to most of a second."""

from __future__ import annotations

import json
import subprocess
import sys

CODE = """
import json, sys, tempfile
import numpy as np
from calibrate.hand.model import load_hand
from calibrate.hand.outputs import write_hand_outputs
from calibrate.hand.pipeline import HandOptions, calibrate_hand
from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand
sim = simulate_hand(load_hand(), np.random.default_rng(1), HandSimulationOptions(frames=300, cycles=2), seed=1)
cal = calibrate_hand(session_of(sim), HandOptions(circle_fit=sys.argv[1] if sys.argv[1] != "-" else None),
                     capture=sim.capture)
with tempfile.TemporaryDirectory() as folder:
    write_hand_outputs(cal, folder + "/out")
print(json.dumps(sorted(sys.modules)))
"""


def _loaded(circle: str) -> set:
    done = subprocess.run([sys.executable, "-c", CODE, circle], capture_output=True, text=True, check=True)
    return set(json.loads(done.stdout.splitlines()[-1]))


def test_the_default_hand_calibration_and_its_outputs_leave_scipy_yourdfpy_and_trimesh_unloaded():
    loaded = _loaded("-")
    assert "calibrate.hand.fit" in loaded and "calibrate.hand.urdf" in loaded
    for module in ("scipy", "scipy.linalg", "yourdfpy", "trimesh"):
        assert module not in loaded, module

