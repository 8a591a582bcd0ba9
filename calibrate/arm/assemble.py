"""The session-wide refinement set up from the closed-form result: its frames, start and fixed parameters.

:func:`refine_inputs` gathers what :func:`calibrate.arm.refine.refine_arm` takes (every sweep's
samples with its readings or fitted angles, the markers in their links' frames, the parameters the
design fixes, the static poses appended); :func:`refine` runs it, :func:`refine_from` from them. The
joint compliances the data support are added by :func:`calibrate.arm.compliance.refine_with_compliance`.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.chain import chain_from_dh
from ..kinematics.dh import fixed_parameters, placement_parameters
from .model import FrameSet
from .placement import determined_placement
from .posed import with_poses
from .sweeps import follow_ratios, frame_configurations, frame_readings, where


def frame_set(session, captures, links, labels, angles, fits):
    """The refinement's frames: every sweep's samples of ``labels``, its readings or fitted angles.

    Returns the :class:`FrameSet` and the samples the per-sweep fits rejected (F, M).
    """
    observations, configurations, moving, pinned, groups, rejected, names = [], [], [], [], [], [], []
    follows = []
    for g, sweep in enumerate(sorted(session.sweeps, key=lambda s: s.joint)):
        capture, fit = captures[sweep.joint], fits[sweep.joint]
        T = capture.n_frames
        positions = np.full((T, len(labels), 3), np.nan)
        outlier = np.zeros((T, len(labels)), dtype=bool)
        for m, label in enumerate(labels):
            if label in capture.labels:
                positions[:, m] = capture.marker(label)
            if fit.rejected is not None and label in fit.markers:
                outlier[:, m] = fit.rejected[:, fit.markers.index(label)]
        q = np.tile(session.home, (T, 1))
        ratio = np.zeros(len(session.home))
        readings = frame_readings(session, sweep, capture)
        if readings is not None:
            q = frame_configurations(session, sweep, capture)  # physical: a coupled reading moves several joints
            pin = np.ones(T, dtype=bool)
        else:
            motion = angles[sweep.joint]
            frames = np.arange(T)
            known = np.isfinite(motion)
            motion = np.interp(frames, frames[known], motion[known]) if known.any() else np.zeros(T)
            q[:, sweep.joint] = sweep.start + motion
            pin = np.zeros(T, dtype=bool)
            pin[0] = True
            q[0, sweep.joint] = sweep.start
            column = follow_ratios(session.coupling, sweep.joint)
            if column is not None:              # the moving reading also moves the joints it is coupled into
                q += np.outer(q[:, sweep.joint] - sweep.start, column)
                ratio[:] = column
        observations.append(positions)
        follows.append(np.tile(ratio, (T, 1)))
        configurations.append(q)
        moving.append(np.full(T, sweep.joint))
        pinned.append(pin)
        groups.append(np.full(T, g))
        rejected.append(outlier)
        names.append(where(sweep))
    frames = FrameSet(observations=np.concatenate(observations), configurations=np.concatenate(configurations),
                      moving=np.concatenate(moving), pinned=np.concatenate(pinned), groups=np.concatenate(groups),
                      group_names=tuple(names),
                      follow=np.concatenate(follows) if any(f.any() for f in follows) else None)
    return frames, np.concatenate(rejected)


def refine_inputs(session, captures, links, homes, angles, fits, dh, tool_point, directions, options, pose_data=None):
    """The arguments of :func:`calibrate.arm.refine.refine_arm` from the closed-form result (static poses appended)."""
    chain = chain_from_dh(dh.rows, tool_point=tool_point)
    poses_home = dh.base @ chain.link_poses(session.home)[0]
    labels = [label for label, link in links.items() if link > 0 and label in homes]
    local = {label: np.linalg.solve(poses_home[links[label]], np.append(homes[label], 1.0))[:3] for label in labels}
    frames, rejected = frame_set(session, captures, links, labels, angles, fits)
    if pose_data is not None:
        frames, rejected, labels, local = with_poses(pose_data, frames, rejected, labels, links, local, dh.rows, dh.base)
    fixed = fixed_parameters(dh.rows, directions, options.thresholds)
    placement = placement_parameters(dh.rows, directions, options.thresholds)
    if placement:          # a prismatic joint: free the placement parameters this session determines
        fixed = determined_placement(dh.rows, dh.base, fixed, frames, [links[label] for label in labels],
                                     np.array([local[label] for label in labels]), frames.start_angles, placement)
    return {"rows": dh.rows, "base": dh.base, "fixed": fixed, "frames": frames,
            "marker_links": [links[label] for label in labels], "local": local, "rejected": rejected}


def refine(session, captures, links, homes, angles, fits, dh, tool_point, directions, options, pose_data=None):
    """Set up and run :func:`calibrate.arm.refine.refine_arm` from the closed-form result (static poses appended)."""
    return refine_from(refine_inputs(session, captures, links, homes, angles, fits, dh, tool_point, directions, options,
                                     pose_data), options)


def refine_from(inputs, options):
    """:func:`calibrate.arm.refine.refine_arm` of :func:`refine_inputs`'s arguments, robust, with the assumption tests."""
    from .refine import refine_arm

    return refine_arm(inputs["rows"], inputs["base"], inputs["fixed"], inputs["frames"], inputs["marker_links"],
                      inputs["local"], rejected=inputs["rejected"], robust=options.robust,
                      assumptions=options.assumptions)
