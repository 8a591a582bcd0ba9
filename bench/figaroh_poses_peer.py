"""FIGAROH's D-optimal posture selection as a peer: runs inside FIGAROH's own environment (a subprocess of
bench/plan.py --poses), never imports calibrate.

    <figaroh venv>/bin/python bench/figaroh_poses_peer.py WORK_DIR

WORK_DIR holds ``job.json`` (the URDF, its tool frame, the joint names, how many postures to choose) and
``candidates.csv`` (one candidate configuration per row, rad or m, in the joints' order). The selection is
FIGAROH's own (``figaroh.optimal.base_optimal_calibration``): the base kinematic regressor of the tool point
(full kinematic parameters, the base and the point on the tool unknown, as bench/figaroh_peer.py calibrates),
one information matrix per candidate, the SOCP relaxation of D-optimality (``SOCPOptimizer``, CVXOPT), then,
at a fixed count, the ``count`` candidates of largest weight. Writes ``result.json``: the chosen candidates'
indices, the SOCP's CPU seconds, the count of weights above FIGAROH's own threshold (1e-5).
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np


def main(work: Path) -> int:
    import pinocchio as pin
    from figaroh.calibration.base_calibration import BaseCalibration
    from figaroh.calibration.calibration_tools import calculate_base_kinematics_regressor
    from figaroh.optimal.base_optimal_calibration import BaseOptimalCalibration, SOCPOptimizer

    logging.disable(logging.CRITICAL)
    job = json.loads((work / "job.json").read_text())
    candidates = np.loadtxt(work / "candidates.csv", delimiter=",", ndmin=2)
    model = pin.buildModelFromUrdf(job["urdf"])
    q = np.zeros((len(candidates), model.nq))
    for k, name in enumerate(job["joints"]):
        q[:, model.joints[model.getJointId(name)].idx_q] = candidates[:, k]
    with open(work / "data.csv", "w") as out:       # FIGAROH's loader wants a data file; the points are unused here
        out.write(",".join(["x1", "y1", "z1"] + list(job["joints"])) + "\n")
        for row in candidates:
            out.write(",".join(repr(float(v)) for v in np.r_[np.zeros(3), row]) + "\n")
    (work / "config.yaml").write_text(f"""tasks:
  calibration:
    enabled: true
    type: calibration
    kinematics:
      base_frame: universe
      tool_frame: {job["tool_frame"]}
    measurements:
      markers:
        - ref_joint: {job["joints"][-1]}
          measurable_dof: [true, true, true, false, false, false]
    parameters:
      calibration_level: full_params
      include_non_geometric: false
    data:
      source_file: {work / "data.csv"}
      number_of_samples: {len(candidates)}
""")

    class Robot:
        def __init__(self):
            self.model = model
            self.data = model.createData()
            self.q0 = pin.neutral(model)

    class Points(BaseCalibration):
        def cost_function(self, var):
            return np.zeros(1)

    robot = Robot()
    calibration = Points(robot, str(work / "config.yaml"))
    calibration.calib_config["known_baseframe"] = False
    calibration.calib_config["known_tipframe"] = False
    config = dict(calibration.calib_config, NbSample=len(candidates))
    start = time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):
        _, base_regressor, _, _, _ = calculate_base_kinematics_regressor(q, robot.model, robot.data, config)
        regressor = BaseOptimalCalibration.rearrange_rb(None, base_regressor, config)
        _, pool = BaseOptimalCalibration.sub_info_matrix(None, regressor, config)
        weights, ranked = SOCPOptimizer(pool, config).solve()
    seconds = time.process_time() - start
    chosen = [int(i) for i in list(ranked)[:job["count"]]]
    (work / "result.json").write_text(json.dumps({"chosen": chosen, "seconds": seconds,
                                                  "above_threshold": int(sum(w > 1e-5 for w in weights)),
                                                  "parameters": int(regressor.shape[1])}))
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
