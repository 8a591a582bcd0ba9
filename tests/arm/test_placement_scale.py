"""Which placement parameters of a prismatic axis a session determines does not depend on how many frames show it.

A determined parameter stays determined, an undetermined one undetermined, when every sweep has a thousand times
the frames along the same path: the information grows a thousandfold, the variance inflations (on the
information scaled to a unit diagonal) do not. The Stanford arm's sweeps of a plan, 40 frames against 40,000.
"""

from __future__ import annotations

import numpy as np

from calibrate.arm.placement import determined_placement
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.dh import ParallelThresholds, placement_parameters
from calibrate.plan.predict import Plan, geometry, plan_frame_set
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm


def test_the_determined_placement_does_not_depend_on_the_frame_count():
    nominal = load_model("stanford_arm")
    sim = simulate_arm(nominal, np.random.default_rng(3), robot="stanford_arm",
                       options=ArmSimulationOptions(frames=40, placement_translation=0.0, placement_rotation=0.0,
                                                    readings=True))
    geo = geometry(nominal, sim.home, nominal.limits)
    plan = Plan(ends=tuple(sim.sweep_ends), frames=(40,) * nominal.n_joints,
                markers=tuple((label, link, tuple(sim.marker_points[label])) for label, link in sim.marker_links.items()
                              if label != "TCP"))
    _, directions = geo.chain.axis_lines(geo.home)
    candidates = placement_parameters(geo.chain.dh, directions, ParallelThresholds())
    _, links, local = plan.labelled(geo)

    def freed(count):
        frames = plan_frame_set(geo, plan, links, local, True, count)
        theta = frames.configurations[np.arange(frames.n_frames), frames.moving]
        fixed = determined_placement(geo.chain.dh, np.eye(4), set(geo.fixed), frames, links, local, theta, candidates)
        return set(candidates) - fixed

    few = freed(40)
    assert 0 < len(few) < len(candidates)          # some freed, some held: the case decides something
    assert freed(40_000) == few
