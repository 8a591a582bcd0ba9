"""Static poses in ``calibrate arm``: the pose sets of a session as frame groups, their fit and their verdict.

A session's ``[[poses]]`` are captures of the robot at arbitrary configurations with readings of
every joint and the markers' links declared (:class:`calibrate.io.session.PoseSet`). They become
frame groups of the session model (:class:`calibrate.arm.model.FrameSet`, ``moving = -1``: every
joint pinned to its physical value, the coupling applied to the readings).

- Poses alone (:func:`pose_calibration`): the whole-model maximum-likelihood fit of
  :func:`calibrate.arm.poses.fit_poses` from the nominal table, the base and the markers' positions
  on their links registered from the data, the parameters the poses do not determine left at the
  nominal's value and reported.
- Sweeps and poses (:func:`with_poses`): the pose groups are appended to the sweeps' frames of the
  session-wide refinement, which starts from the sweeps' closed form.

The verdict of the poses (:func:`pose_residuals`, :func:`pose_verdict`) follows the arm's rules
(:mod:`calibrate.arm.verdict`): the calibrated model driven by the readings must explain every
pose within what the noise allows. The noise yardstick needs no kinematic model: markers on one
link keep their distances, so the spread of those distances over the poses measures the noise.
A pose whose every marker contradicts the model (a wrong reading), a marker most of whose samples
do (a marker on another link than declared), and two markers of one link that do not keep their
distance are named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import SessionError
from ..estimation.verdict import Verdict, verdict_from
from ..io.reader import read_capture
from ..kinematics.chain import chain_from_dh
from ..kinematics.dh import DHResult, ParallelThresholds, dh_chain_rows, parallelism, parameter_status
from ..kinematics.gravity import chain_masses, flange_payload
from .compliance import refine_with_compliance
from .crossval import cross_validated
from .model import FrameSet
from .poses import fit_poses
from .verdict import MARKER_REJECTED_FAILED, REJECTED_SUSPECT, judge

#: model noise over the rigid bodies' noise (per coordinate) above which the poses are suspect, failed
POSE_SUSPECT, POSE_FAILED = 2.0, 10.0
#: a pair of markers of one link whose distance spreads more than this many times the pooled noise
#: (and more than :data:`RIGID_FLOOR`) is not on one rigid link
RIGID_FAILED, RIGID_FLOOR = 8.0, 0.5e-3
#: noise levels below this (m) are rounding, not evidence
FLOOR = 1e-6


@dataclass(frozen=True, eq=False)
class PoseData:
    """The static poses of a session as frame groups.

    Attributes
    ----------
    frames : FrameSet
        One group per pose set (group 0 the first ``[[poses]]``), every joint pinned.
    labels : tuple of str
        Markers, in the order of ``frames.observations``' second axis.
    links : tuple of int
        Link (0: base, 1..n) of each marker, as declared.
    names : tuple of str
        Per pose set, for messages: "poses 1 (file.csv)".
    files : tuple of str
    warnings : tuple of str
    """

    frames: FrameSet
    labels: tuple[str, ...]
    links: tuple[int, ...]
    names: tuple[str, ...]
    files: tuple[str, ...]
    warnings: tuple[str, ...] = ()


def _declared_links(session, pose_set, where: str) -> dict[str, int]:
    """Label -> link of the markers a pose set uses: the session's [markers], its own, its tcp_marker (last link)."""
    links = {label: link for link, labels in session.markers.items() for label in labels}
    for link, labels in pose_set.markers.items():
        for label in labels:
            if label in links and links[label] != link:
                raise SessionError(f"{session.path}: {where}: marker '{label}' is on link{link} here but on "
                                   f"link{links[label]} in [markers]; a marker is on one link")
            links[label] = link
    if pose_set.tcp_marker:
        links.setdefault(pose_set.tcp_marker, session.model.n_joints)
    return links


def load_pose_sets(session, captures: dict | None = None, *, known_links: dict | None = None) -> PoseData | None:
    """The session's ``[[poses]]`` as frame groups (None without any).

    Parameters
    ----------
    session : ArmSession
    captures : dict, optional
        Capture file name -> :class:`Capture` in place of reading the files.
    known_links : dict, optional
        Label -> link of markers the sweeps assigned; a pose set that puts one elsewhere is refused.

    Raises
    ------
    SessionError
        A declared marker missing from its capture, fewer frames than poses, a marker on two links.
    """
    if not session.poses:
        return None
    captures = captures or {}
    per_set, labels, links, warnings, names, files = [], [], {}, [], [], []
    for k, pose_set in enumerate(session.poses, start=1):
        name = pose_set.capture.name
        where = f"poses {k} ({name})"
        capture = captures.get(name) or read_capture(pose_set.source)
        count = len(pose_set.poses)
        if capture.n_frames != count:   # frame or row k shows pose k: a pose missing or extra shifts every later one
            raise SessionError(f"{session.path}: {where}: {count} poses but {capture.n_frames} frames or rows; expected "
                               "one frame or row per pose, in order")
        declared = _declared_links(session, pose_set, where)
        own = {label for labels in pose_set.markers.values() for label in labels} | (
            {pose_set.tcp_marker} if pose_set.tcp_marker else set())
        missing = [label for label in declared if label in own and label not in capture.labels]
        declared = {label: link for label, link in declared.items() if label in capture.labels}
        if missing:
            raise SessionError(f"{session.path}: {where}: no marker {', '.join(repr(m) for m in missing)} in the capture "
                               f"(it has {', '.join(capture.labels)}); expected every marker the pose set declares")
        ignored = [label for label in capture.labels if label not in declared]
        if ignored:
            warnings.append(f"{where}: markers {', '.join(ignored)} are on no declared link and were not used")
        for label, link in declared.items():
            if known_links and label in known_links and known_links[label] != link:
                raise SessionError(f"{session.path}: {where}: marker '{label}' is declared on link{link} but the sweeps "
                                   f"put it on link{known_links[label]}; a marker is on one link")
            if label in links and links[label] != link:
                raise SessionError(f"{session.path}: {where}: marker '{label}' is on link{link} here and on "
                                   f"link{links[label]} in an earlier pose set")
            if label not in links:
                links[label] = link
                labels.append(label)
        readings = np.asarray(pose_set.poses, dtype=float)
        physical = session.coupling.physical(readings) if session.coupling is not None else readings
        per_set.append((capture, physical, count))
        names.append(where)
        files.append(name)
    observations, configurations, groups = [], [], []
    for g, (capture, physical, count) in enumerate(per_set):
        block = np.full((count, len(labels), 3), np.nan)
        for m, label in enumerate(labels):
            if label in capture.labels:
                block[:, m] = capture.marker(label)[:count]
        observations.append(block)
        configurations.append(physical)
        groups.append(np.full(count, g))
    F = sum(count for _, _, count in per_set)
    frames = FrameSet(observations=np.concatenate(observations), configurations=np.concatenate(configurations),
                      moving=np.full(F, -1), pinned=np.ones(F, dtype=bool), groups=np.concatenate(groups),
                      group_names=tuple(names))
    return PoseData(frames=frames, labels=tuple(labels), links=tuple(links[label] for label in labels),
                    names=tuple(names), files=tuple(files), warnings=tuple(warnings))


def pose_status(rows, home, thresholds: ParallelThresholds) -> list[dict[str, str]]:
    """Per row and parameter, what a pose fit may identify: the gauge and the parallel-axis conventions stay.

    Unlike a sweep, a pose set locates a prismatic axis's neighbours too, so the placement
    conventions of :func:`calibrate.kinematics.dh.parameter_status` are not imposed; whatever the
    poses do not determine is found from the data (:func:`calibrate.arm.poses.identifiable`).
    """
    _, directions = chain_from_dh(rows).axis_lines(home)
    status = parameter_status(rows, directions, thresholds)
    n = len(rows)
    for j in range(n - 1):
        near = parallelism(directions[j], directions[j + 1]) <= thresholds.near_parallel
        for key in ("a", "alpha", "d", "theta"):
            if status[j][key] == "convention" and not (key == "d" and near):
                status[j][key] = "identified"
    return status


def _fixed(status) -> set[tuple[int, str]]:
    return {(j, key) for j, entry in enumerate(status) for key, value in entry.items() if value != "identified"}


def with_poses(data: PoseData, frames: FrameSet, rejected: np.ndarray, labels: list, links: dict, local: dict,
               rows, base) -> tuple[FrameSet, np.ndarray, list, dict]:
    """The sweeps' frames of the refinement with the pose groups appended (sweep markers and new ones merged).

    ``local`` (label -> position in its link frame) gains the pose-only markers, registered at the
    closed-form ``rows`` and ``base``. Returns frames, rejected (F, M), labels and ``local``.
    """
    merged = list(labels) + [label for label in data.labels if label not in labels]
    sweeps_obs = np.full((frames.n_frames, len(merged), 3), np.nan)
    sweeps_obs[:, :len(labels)] = frames.observations
    poses_obs = np.full((data.frames.n_frames, len(merged), 3), np.nan)
    for m, label in enumerate(data.labels):
        poses_obs[:, merged.index(label)] = data.frames.observations[:, m]
    new = [label for label in merged if label not in local]
    local = dict(local)
    if new:
        index = [data.labels.index(label) for label in new]
        sub = FrameSet(observations=data.frames.observations[:, index], configurations=data.frames.configurations,
                       moving=data.frames.moving, pinned=data.frames.pinned, groups=data.frames.groups,
                       group_names=data.frames.group_names)
        chain = chain_from_dh(rows)
        poses = base @ chain.link_poses(sub.configurations)
        for m, label in enumerate(new):
            link = data.links[index[m]]
            seen = np.isfinite(sub.observations[:, m]).all(axis=1)
            if not seen.any():
                raise SessionError(f"marker '{label}' is declared in the [[poses]] but seen in none of them")
            inverse = np.linalg.inv(poses[seen, link])
            points = np.einsum("fij,fj->fi", inverse[:, :3, :3], sub.observations[seen, m]) + inverse[:, :3, 3]
            local[label] = points.mean(axis=0)
        for label in new:
            links[label] = data.links[data.labels.index(label)]
    shift = frames.n_groups
    combined = FrameSet(observations=np.concatenate([sweeps_obs, poses_obs]),
                        configurations=np.concatenate([frames.configurations, data.frames.configurations]),
                        moving=np.concatenate([frames.moving, data.frames.moving]),
                        pinned=np.concatenate([frames.pinned, data.frames.pinned]),
                        groups=np.concatenate([frames.groups, data.frames.groups + shift]),
                        group_names=frames.group_names + data.frames.group_names,
                        follow=None if frames.follow is None else np.concatenate(
                            [frames.follow, np.zeros_like(data.frames.configurations)]))
    wide = np.zeros((combined.n_frames, len(merged)), dtype=bool)
    wide[:frames.n_frames, :len(labels)] = rejected
    return combined, wide, merged, {label: local[label] for label in merged}


@dataclass(frozen=True)
class PoseResiduals:
    """The residual figures of one pose set (m): what the calibrated model at the readings leaves.

    ``model_rms`` is the 3D RMS over the samples used; ``model_sigma`` the per-coordinate noise
    it implies (the fit's degrees of freedom shared out by samples); ``rigid_sigma`` the noise
    per coordinate the markers of one link show by keeping their distances (None with one marker
    per link); ``ratio`` their quotient, about 1 when one robot at the readings explains the poses.
    """

    set: int                       #: 1-based
    file: str
    poses: int
    samples: int
    rejected: int
    model_rms: float
    model_sigma: float | None
    rigid_sigma: float | None
    worst_marker: str | None
    worst_marker_rms: float | None
    worst_pose: int | None         #: 1-based
    worst_pose_rms: float | None

    @property
    def ratio(self) -> float | None:
        if self.model_sigma is None or not self.rigid_sigma:
            return None
        return self.model_sigma / self.rigid_sigma

    def to_dict(self) -> dict:
        return {"set": self.set, "file": self.file, "poses": self.poses, "samples": self.samples,
                "rejected": self.rejected, "model_sigma_m": self.model_sigma,
                "model_rms_m": self.model_rms if math.isfinite(self.model_rms) else None,   # None: no sample used
                "rigid_sigma_m": self.rigid_sigma, "ratio": self.ratio, "worst_marker": self.worst_marker,
                "worst_marker_rms_m": self.worst_marker_rms, "worst_pose": self.worst_pose,
                "worst_pose_rms_m": self.worst_pose_rms}


@dataclass(frozen=True, eq=False)
class PoseFit:
    """What the static poses gave a calibration: residuals, flags and the parameters they left nominal."""

    residuals: tuple[PoseResiduals, ...]
    undetermined: tuple[tuple[int, str], ...]     #: (0-based row, key) left at the nominal's value
    flagged: tuple[dict, ...]                       #: poses and markers that contradict the model
    rigid: tuple[dict, ...]                         #: pairs of one link's markers: distance spread, m
    alone: bool                                     #: True: the poses were the only data

    def to_dict(self) -> dict:
        return {"alone": self.alone, "residuals": [r.to_dict() for r in self.residuals],
                "undetermined": [{"joint": j + 1, "parameter": key,
                                  "reason": "the poses do not determine it (in the span of the other parameters)"}
                                 for j, key in self.undetermined],
                "flagged": list(self.flagged), "rigid_pairs": list(self.rigid)}


def _rigid_pairs(observations: np.ndarray, labels, links) -> list[dict]:
    """Per pair of markers on one moving link: the robust spread of their distance over the poses (m)."""
    out = []
    links = list(links)
    for i in range(len(labels)):
        for k in range(i + 1, len(labels)):
            if links[i] != links[k] or links[i] == 0:
                continue
            distance = np.linalg.norm(observations[:, i] - observations[:, k], axis=1)
            distance = distance[np.isfinite(distance)]
            if len(distance) < 5:
                continue
            spread = 1.4826 * float(np.median(np.abs(distance - np.median(distance))))
            out.append({"markers": [labels[i], labels[k]], "link": int(links[i]), "poses": int(len(distance)),
                        "distance_m": float(np.median(distance)), "spread_m": spread})
    return out


def pose_residuals(refinement, data: PoseData, labels, links, first: int) -> tuple[tuple[PoseResiduals, ...], list, list]:
    """Per pose set the figures of :class:`PoseResiduals`, the flagged poses and markers, the rigid pairs.

    ``first`` is the refinement's first frame of the poses; ``labels``/``links`` the refinement's markers.
    """
    residual = refinement.residual[first:]
    used = refinement.used[first:]
    rejected = refinement.rejected[first:]
    free = 6 + len(refinement.free) + 3 * len(labels)
    total_samples = max(int(refinement.used.sum()), 1)
    out, flagged, rigid_all = [], [], []
    groups = data.frames.groups
    for g, (name, file) in enumerate(zip(data.names, data.files)):
        inside = groups == g
        e, u, r = residual[inside], used[inside], rejected[inside]
        squared = (e ** 2).sum(axis=2)
        samples = int(u.sum())
        rms = float(np.sqrt(squared[u].mean())) if samples else float("nan")
        dof = 3 * samples - free * samples / total_samples
        sigma = float(np.sqrt(squared[u].sum() / dof)) if samples and dof > 0 else None
        obs = np.where(u[..., None] | r[..., None], data_observations(data, labels)[inside], np.nan)
        pairs = _rigid_pairs(obs, labels, links)
        for pair in pairs:
            pair["set"] = g + 1
        rigid_all += pairs
        spreads = [p["spread_m"] for p in pairs]
        rigid_sigma = float(np.sqrt(np.median(np.square(spreads)) / 2.0)) if spreads else None
        if rigid_sigma is not None and rigid_sigma < FLOOR:
            rigid_sigma = None  # exactly rigid: the points come from a rigid-body fit, their noise is not visible
        worst_marker = worst_rms = worst_pose = worst_pose_rms = None
        if samples:
            per_marker = np.array([np.sqrt(squared[u[:, m], m].mean()) if u[:, m].any() else 0.0 for m in range(len(labels))])
            m = int(np.argmax(per_marker))
            worst_marker, worst_rms = labels[m], float(per_marker[m])
            per_pose = np.array([np.sqrt(squared[f][u[f]].mean()) if u[f].any() else 0.0 for f in range(len(u))])
            f = int(np.argmax(per_pose))
            worst_pose, worst_pose_rms = f + 1, float(per_pose[f])
        out.append(PoseResiduals(set=g + 1, file=file, poses=int(inside.sum()), samples=samples, rejected=int(r.sum()),
                                 model_rms=rms, model_sigma=sigma, rigid_sigma=rigid_sigma, worst_marker=worst_marker,
                                 worst_marker_rms=worst_rms, worst_pose=worst_pose, worst_pose_rms=worst_pose_rms))
        seen = u | r
        for f in np.flatnonzero(r.any(axis=1)):
            size = np.linalg.norm(e[f], axis=1)
            markers = [labels[m] for m in np.flatnonzero(r[f])]
            agreeing = [links[m] for m in np.flatnonzero(u[f])]
            flagged.append({"set": g + 1, "file": file, "pose": int(f + 1), "markers": markers,
                            "seen": int(seen[f].sum()), "error_m": float(size[r[f]].max()),
                            "first_link": int(min(links[m] for m in np.flatnonzero(r[f]))),
                            "agreeing_links": sorted(set(int(k) for k in agreeing))})
        for m, label in enumerate(labels):
            if seen[:, m].any() and r[:, m].sum() > 0:
                flagged.append({"set": g + 1, "file": file, "marker": label, "rejected": int(r[:, m].sum()),
                                "seen": int(seen[:, m].sum())})
    return tuple(out), flagged, rigid_all


def data_observations(data: PoseData, labels) -> np.ndarray:
    """The pose frames' observations in the order of ``labels`` (NaN for markers the poses lack), (F, M, 3)."""
    out = np.full((data.frames.n_frames, len(labels), 3), np.nan)
    for m, label in enumerate(labels):
        if label in data.labels:
            out[:, m] = data.frames.observations[:, data.labels.index(label)]
    return out


def pose_verdict(residuals, flagged, rigid) -> tuple[list[str], list[str]]:
    """The failed and suspect reasons of the poses (see the module docstring)."""
    failed, suspect = [], []
    pooled = [p["spread_m"] for p in rigid]
    noise = math.sqrt(float(np.median(np.square(pooled)))) if pooled else None
    for pair in rigid:
        if noise is not None and pair["spread_m"] > max(RIGID_FAILED * noise, RIGID_FLOOR):
            failed.append(f"poses {pair['set']}: markers '{pair['markers'][0]}' and '{pair['markers'][1]}' (declared on "
                          f"link{pair['link']}) change their distance by {pair['spread_m'] * 1e3:.3f} mm (robust spread) "
                          f"where the link's other pairs show {noise * 1e3:.3f} mm: they are not on one rigid link")
    for item in flagged:
        if "marker" in item and item["seen"] and item["rejected"] > MARKER_REJECTED_FAILED * item["seen"]:
            failed.append(f"poses {item['set']} ({item['file']}): {item['rejected']} of the {item['seen']} samples of "
                          f"marker '{item['marker']}' contradict the calibrated model: is it on the link the pose set "
                          "declares, and is its label right?")
    for item in flagged:
        if "pose" in item and len(item["markers"]) >= 2 and 2 * len(item["markers"]) >= item["seen"] and \
                item["error_m"] > 10 * FLOOR:  # not rounding (a noise-free capture stored in float32)
            first = item["first_link"]
            below = [k for k in item["agreeing_links"] if 0 < k < first]
            joints = f"joint {first}" if below and max(below) + 1 == first else f"joints {max(below or [0]) + 1}..{first}"
            cause = (f"markers from link{first} on disagree, those of link{max(below)} agree: a wrong reading of "
                     f"{joints}" if below else f"a wrong reading (of {joints}?)")
            suspect.append(f"poses {item['set']} ({item['file']}): pose {item['pose']}: {len(item['markers'])} of its "
                           f"{item['seen']} markers contradict the calibrated model (up to {item['error_m'] * 1e3:.2f} mm) "
                           f"and were left out; {cause}, or the robot still moving?")
    for r in residuals:
        name = f"poses {r.set} ({r.file})"
        if not r.samples or not math.isfinite(r.model_rms):
            failed.append(f"{name}: the calibrated model explains none of its samples")
            continue
        if r.ratio is not None and r.model_sigma > FLOOR:
            text = (f"{name}: the calibrated model leaves {r.model_rms * 1e3:.3f} mm RMS ({r.model_sigma * 1e3:.3f} mm "
                    f"per coordinate) where the markers of one link show {r.rigid_sigma * 1e3:.3f} mm of noise "
                    f"(ratio {r.ratio:.2f}); worst pose {r.worst_pose} ({r.worst_pose_rms * 1e3:.3f} mm)")
            if r.ratio > POSE_FAILED:
                failed.append(text + ": the poses do not describe this robot at these readings")
            elif r.ratio > POSE_SUSPECT:
                suspect.append(text + ": effects beyond the geometric model (elasticity, backlash) or reading errors")
        if r.rejected and r.rejected > REJECTED_SUSPECT * (r.samples + r.rejected) and (r.model_sigma or 0.0) > FLOOR:
            suspect.append(f"{name}: {r.rejected} of {r.samples + r.rejected} samples "
                           f"({100 * r.rejected / (r.samples + r.rejected):.1f}%) left out as outliers")
    return failed, suspect


def combined_verdict(verdict: Verdict, failed, suspect) -> Verdict:
    """``verdict`` (the sweeps') with the poses' reasons added, the failed ones first."""
    if not failed and not suspect:
        return verdict
    if verdict.status == "failed":
        return Verdict("failed", tuple(failed) + verdict.reasons + tuple(suspect))
    return verdict_from(failed, list(verdict.reasons) + list(suspect))


def pose_effect(data: PoseData, refinement, verdict: Verdict, first: int, links: dict):
    """Sweeps and poses: the poses' figures and the verdict with their reasons, or why they were not used.

    ``first`` is the refinement's first frame of the poses; ``links`` label -> link of its markers.
    Returns (PoseFit or None, verdict, a warning or None).
    """
    if refinement is None:
        return None, verdict, ("the [[poses]] were not used: they enter the session-wide refinement, which did not run "
                               "(method thesis, --no-refine, or a prismatic joint)")
    labels = list(refinement.labels)
    residuals, flagged, rigid = pose_residuals(refinement, data, labels, [links[label] for label in labels], first)
    failed, suspect = pose_verdict(residuals, flagged, rigid)
    fit = PoseFit(residuals=residuals, undetermined=(), flagged=tuple(flagged), rigid=tuple(rigid), alone=False)
    return fit, combined_verdict(verdict, failed, suspect), None


#: observations (3 per sample) per estimated parameter below which static poses cannot judge their own fit
MIN_OBSERVATIONS_PER_PARAMETER = 1.5


def too_few_poses(nominal, nominal_rows, fixed, undetermined, refinement, labels, links, frames) -> list[str]:
    """Failed reasons of a static-pose calibration whose poses cannot determine what they should (issue 31).

    The parameters the poses leave undetermined beyond those no pose design determines (random
    configurations within the joint limits: :func:`calibrate.arm.poses.structurally_undetermined`) are
    kept at the nominal's values unchecked, and fewer than ``MIN_OBSERVATIONS_PER_PARAMETER``
    observations per estimated parameter leave no residual to judge the fit by: either is a model the
    data do not support (the TIAGo file cut to 2 postures was ok at 234 mm held out).
    """
    from .poses import STRUCTURAL_POSES, structurally_undetermined

    rng = np.random.default_rng(0)
    lower = np.array([j.limits[0] if j.limits else -np.pi for j in nominal.joints], dtype=float)
    upper = np.array([j.limits[1] if j.limits else np.pi for j in nominal.joints], dtype=float)
    configurations = rng.uniform(lower, upper, (STRUCTURAL_POSES, len(lower)))
    local = np.array([refinement.local[label] for label in labels])
    structural = structurally_undetermined(nominal_rows, fixed, links, local, refinement.base, configurations)
    missing = sorted(set(undetermined) - structural)
    failed = []
    poses = int(np.count_nonzero(frames.moving < 0))
    if missing:
        failed.append(f"the {poses} poses leave {len(missing)} parameter(s) undetermined that more or more varied poses "
                      f"would determine ({', '.join(f'{key}{j + 1}' for j, key in missing)}): they stay at the nominal's "
                      "values, unchecked; add poses that move every joint over its range")
    estimated = 6 + len(refinement.free) + 3 * len(labels)
    observations = 3 * refinement.samples
    if observations < MIN_OBSERVATIONS_PER_PARAMETER * estimated:
        failed.append(f"{observations} observations ({refinement.samples} marker samples) for {estimated} estimated "
                      f"parameters: fewer than {MIN_OBSERVATIONS_PER_PARAMETER:g} per parameter leave no residual to judge "
                      "the fit by; add poses")
    return failed


def pose_calibration(session, options, data: PoseData, nominal, progress, captures: dict | None = None) -> dict:
    """The fields of an :class:`calibrate.arm.pipeline.ArmCalibration` of static poses alone.

    The whole-model fit from the nominal (:func:`calibrate.arm.poses.fit_poses`); the status of
    each parameter says which the poses determined ("undetermined": left at the nominal's value).
    """
    home = session.home
    nominal_rows, nominal_tool = dh_chain_rows(nominal, home)
    status = pose_status(nominal_rows, home, options.thresholds)
    fixed = _fixed(status)
    frames, labels, links = data.frames, list(data.labels), list(data.links)
    progress(f"fitting the whole model to {frames.n_frames} static poses")
    refinement, undetermined = fit_poses(nominal_rows, fixed, frames, links, labels, robust=options.robust)
    compliance, notes = None, []
    masses = chain_masses(nominal) if options.compliance else None
    if masses is not None and session.payload is not None:   # what the arm carried during the session
        masses = flange_payload(nominal, masses, *session.payload)
    # the whole-model fit's arguments, from its rigid solution: the compliance test and the cross-validation refit them
    inputs = {"rows": refinement.rows, "base": refinement.base, "local": dict(refinement.local),
              "fixed": set(fixed) | undetermined, "frames": frames, "marker_links": links, "rejected": None}
    if masses is not None:
        progress("testing joint compliance under gravity")
        compliance, refinement, notes = refine_with_compliance(inputs, nominal, masses,
                                                               replace(options, assumptions=False), refinement,
                                                               session.payload)
    for j, key in undetermined:
        status[j][key] = "undetermined"
    rows, base = refinement.rows, refinement.base
    tcp = session.tcp_marker or next((p.tcp_marker for p in session.poses if p.tcp_marker), None)
    tool_point, tool_std, from_marker = np.asarray(nominal_tool, dtype=float), None, False
    covariance = refinement.covariance
    if tcp and tcp in labels:
        last = rows[-1].constant_pose()
        tool_point = np.linalg.solve(last, np.append(refinement.local[tcp], 1.0))[:3]
        from_marker = True
        block = refinement.block(tcp)
        if covariance is not None and np.isfinite(covariance[block, block]).all():
            tool_std = np.sqrt(np.maximum(np.diag(last[:3, :3].T @ covariance[block, block] @ last[:3, :3]), 0.0))
    base_std = None
    if covariance is not None and np.isfinite(covariance[refinement.block("base"), refinement.block("base")]).all():
        spread = np.sqrt(np.maximum(np.diag(covariance[refinement.block("base"), refinement.block("base")]), 0.0))
        base_std = {"rotation_rad": spread[:3], "translation_m": spread[3:]}
    residuals, flagged, rigid = pose_residuals(refinement, data, labels, links, 0)
    failed, suspect = pose_verdict(residuals, flagged, rigid)
    failed = failed + too_few_poses(nominal, nominal_rows, fixed, undetermined, refinement, labels, links, frames)
    rows_verdict = judge([], rows=rows, nominal_rows=nominal_rows, status=status)
    verdict = combined_verdict(rows_verdict, failed, suspect)
    chain = chain_from_dh(rows, tool_point=tool_point)
    _, directions = chain_from_dh(nominal_rows).axis_lines(home)
    dh = DHResult(rows=rows, base=base, frames=base @ chain.link_poses(home)[0],
                  parallelism=np.array([parallelism(directions[j], directions[j + 1]) for j in range(len(rows) - 1)]),
                  kinds=tuple("Hayati" if row.convention == "Hayati" else "DH" for row in rows))
    warnings = list(session.warnings) + list(data.warnings) + notes   # loading's notes first (poses beyond limits)
    if undetermined:
        warnings.append("left at the nominal's value, not determined by the poses: " +
                        ", ".join(f"{key}{j + 1}" for j, key in sorted(undetermined)))
    validation = None
    if session.validation is not None and from_marker:
        from .validate import held_out_reasons, validation_errors

        vcapture = (captures or {}).get(session.validation.capture.name) or read_capture(session.validation.source)
        held = replace_tcp(session, tcp)
        if session.coupling is not None:  # held-out readings are the controller's too
            held = replace(held, validation=replace(session.validation,
                                                    poses=session.coupling.physical(session.validation.poses)))
        validation = validation_errors(held, chain, base,
                                       chain_from_dh(nominal_rows, tool_point=nominal_tool), vcapture,
                                       deflected=None if compliance is None else compliance.deflected)
        verdict = combined_verdict(verdict, [], held_out_reasons(validation))  # as a session of sweeps is judged
    elif session.validation is not None:
        warnings.append("the session has validation poses but no tcp_marker: they cannot be checked")
    return dict(session=session, nominal=nominal, nominal_rows=tuple(nominal_rows),
                nominal_tool_point=np.asarray(nominal_tool, dtype=float), rows=rows, std=refinement.std, base=base,
                tool_point=tool_point, axes=(), marker_links=dict(zip(labels, links)), moved_by={}, method="poses",
                dh=dh, forward_rms=(), warnings=tuple(dict.fromkeys(warnings)), inputs=(), tool_from_marker=from_marker,
                status=status, validation=validation, plots=[], options=options, refinement=refinement,
                base_std=base_std, tool_std=tool_std, residuals=(), verdict=verdict, rejected=(), swaps=(),
                poses=PoseFit(residuals=residuals, undetermined=tuple(sorted(undetermined)), flagged=tuple(flagged),
                              rigid=tuple(rigid), alone=True), compliance=compliance,
                cross_validation=cross_validated(inputs, refinement, compliance, tcp))


def pose_lines(fit: PoseFit) -> list[str]:
    """The terminal table of the poses' residuals (what each figure means is in its header)."""
    def mm(value):
        return "-" if value is None else f"{value * 1e3:.3f}"

    lines = ["residuals per pose set, mm: 'model' 3D RMS of the calibration at the readings; 'sigma' the noise per "
             "coordinate it implies; 'rigid' the noise per coordinate the markers of one link show by keeping their "
             "distances ('-': one marker per link); 'ratio' sigma/rigid (about 1 when one robot explains the poses)",
             f"{'poses':<8}{'poses':>7}{'samples':>9}{'left out':>10}{'model':>9}{'sigma':>9}{'rigid':>9}{'ratio':>8}"
             "  worst pose, marker"]
    for r in fit.residuals:
        ratio = "-" if r.ratio is None else f"{r.ratio:.2f}"
        worst = (f"{r.worst_pose} {mm(r.worst_pose_rms)}, {r.worst_marker} {mm(r.worst_marker_rms)}"
                 if r.worst_marker else "-")
        lines.append(f"{'p' + str(r.set):<8}{r.poses:>7}{r.samples:>9}{r.rejected:>10}{mm(r.model_rms):>9}"
                     f"{mm(r.model_sigma):>9}{mm(r.rigid_sigma):>9}{ratio:>8}  {worst}")
    if fit.undetermined:
        lines.append("not determined by the poses (left at the nominal's value): "
                     + ", ".join(f"{key}{j + 1}" for j, key in fit.undetermined))
    elif fit.alone:
        lines.append("every parameter beyond the gauge and the conventions is determined by the poses")
    return lines


def replace_tcp(session, tcp):
    """``session`` with ``tcp_marker`` set (a pose set's own tcp_marker serves the validation)."""
    return session if session.tcp_marker == tcp else replace(session, tcp_marker=tcp)


__all__ = ["PoseData", "PoseFit", "PoseResiduals", "combined_verdict", "pose_effect", "load_pose_sets", "pose_calibration", "pose_lines",
           "pose_residuals", "pose_status", "pose_verdict", "with_poses"]
