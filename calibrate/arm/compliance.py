"""Joint compliance under gravity, identified beside the geometry, where the data support it (issue 29).

A real arm's joints give way under the torque of its own weight: joint j takes ``q_j + c_j tau_j(q)``
instead of ``q_j`` (:mod:`calibrate.kinematics.gravity`; ``tau`` from the nominal model's masses,
``c_j`` in rad/(N m)). A rigid model leaves that as residual structure: the end stops of a large
arm's shoulder sweep, where the load is largest, a millimetre off, taken for outliers.

The compliances are found by variable projection over the session-wide refinement
(:func:`calibrate.arm.refine.refine_arm`): for given ``c`` every frame's configuration is deflected
and the geometry, base, markers and angles are refitted (least squares, the outlier set held); the
residual vector so obtained is a function of ``c`` alone, whose Jacobian is taken by differences
(one refit per candidate, started from the last solution) and Gauss-Newton steps follow. Its
curvature gives the standard deviations, ``sigma^2 (J^T J)^-1``, ``sigma^2`` the refit's residual
variance with its serial-correlation factor.

Screening: one Gauss-Newton step from the rigid fit (one refit per candidate) predicts the cost all
candidates together remove; when that is below ``WALD`` times the residual variance (no more than
noise removes), none could pass its own test and nothing more is fitted. (A sweep's own circle fit
is no yardstick: it absorbs most of a deflection, and the refinement's residual looks like its noise.)

Model selection, by the same rule as the refinement's assumption tests: every joint whose torque
varies over the session is a candidate (a constant torque is an offset, absorbed by ``theta``); all
are fitted together, then the least significant is dropped, and the rest refitted, until each kept
one is positive (a joint yields to its load; a negative value fits some other structure), passes a
Wald test at a false-alarm rate of 1e-6 (``(c/sigma)^2 > 23.9``, sigma with the residual's serial
correlation) and deflects its joint by a size that matters (``MIN_DEFLECTION``) somewhere in the
session. Every criterion is one of significance or of size, none relative to the residual: a gain
asked of the RMS would grow with the noise and refuse a deflection that the data show at 0.5 mm of
noise. The geometric-only fit is what remains when none passes. Each kept joint's share is
measured by refitting without it.

Backlash rides on the same torques: a joint's play is taken up on the side its gravity torque
pushes, ``b_j sign(tau_j) / 2``, which shows only as a step where the torque changes sign; every
revolute joint whose torque spans more than ``MIN_TORQUE_SPAN`` and takes each sign, beyond
``SIDE_TORQUE``, in at least two of the frames that show it is a candidate beside the compliances
(parameters ``n + j``), selected by the same rules but one: the step may come out negative, the joint
sitting on the side against its modelled load. No gear's play does that, yet a real arm shows it (the
TIAGo of ../shared/realdata, joint 7: -3.0 deg, significant at 11 sigma, fixed by the 2 of 37 postures
loaded the other way, and the held-out postures of another day 0.55 mm better with it; the size of the
play FIGAROH's authors report for that joint, the other way round): the joint's side is then set by
something else that changes with the load's sign (the approach direction holding it by friction, a
servo's dead band, a centre of mass on the other side of the axis than the URDF's). It is kept by the
same tests and reported as such, not as a play (:func:`implausible_deflections`). The torques are
evaluated at the read (or fitted) joint values, not at the deflected ones: a second-order error, a
thousandth of the deflection (noise-free data recover c to about 1e-3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..estimation.robust import outliers
from ..kinematics.chain import REVOLUTE, SerialChain
from ..kinematics.gravity import LinkMasses, gravity_torques, load_side

#: chi-square quantile of one degree of freedom at a false-alarm rate of 1e-6 (as the assumption tests)
WALD = 23.93
#: a compliance is kept only when it deflects its joint by more than this somewhere in the session, rad
MIN_DEFLECTION = 2e-5
#: a joint is a candidate when its gravity torque spans more than this over the session, N m
MIN_TORQUE_SPAN = 1.0
#: a backlash candidate's torque must take each sign beyond this, N m, in two frames at least (a sign the nominal
#: masses set, not a rounded zero)
SIDE_TORQUE = 0.1
#: Gauss-Newton steps per fit of the compliances
STEPS = 4
#: a kept compliance that deflects its joint by more than this is reported as another effect, rad
PLAUSIBLE_DEFLECTION = math.radians(0.5)
#: rounds of fit and outlier judgement each time the outliers are judged again
JUDGE_ROUNDS = 3


@dataclass(frozen=True, eq=False)
class Compliance:
    """Joint compliances identified from a session, with their evidence.

    Attributes
    ----------
    values : ndarray, shape (n,)
        c_j per joint, rad/(N m) (m/N for a prismatic joint); 0 where not identified.
    std : ndarray, shape (n,)
        Standard deviations, NaN where not identified.
    kept : tuple of int
        0-based joints whose compliance the data support.
    candidates : tuple of int
        0-based joints whose torque varies over the session (tested).
    shares : dict
        Kept joint -> RMS residual (m) of the fit without that joint's compliance (the others kept).
    rms_rigid, rms : float
        RMS residual (m) of the session-wide fit without any compliance, and with the kept ones.
    max_deflection : ndarray, shape (n,)
        Largest |c_j tau_j| over the session's frames, rad.
    nominal : SerialChain
        The chain the torques are computed on (the nominal model).
    masses : LinkMasses
    """

    values: np.ndarray
    std: np.ndarray
    kept: tuple[int, ...]
    candidates: tuple[int, ...]
    shares: dict
    rms_rigid: float
    rms: float
    max_deflection: np.ndarray
    nominal: SerialChain
    masses: LinkMasses
    #: (n,) b_j, rad: the gear's play, taken up on the side gravity pushes (negative: a step against the load)
    backlash: np.ndarray | None = None
    backlash_std: np.ndarray | None = None
    kept_backlash: tuple[int, ...] = ()
    backlash_shares: dict = field(default_factory=dict)   #: kept joint -> RMS residual without its backlash, m
    #: ("c" or "b", joint) -> (value, std) of each candidate the selection dropped, when it dropped it
    dropped: dict = field(default_factory=dict)
    #: kept backlash joint -> (frames whose load is below -SIDE_TORQUE, frames above +SIDE_TORQUE), of those showing it
    backlash_sides: dict = field(default_factory=dict)

    def deflection(self, q) -> np.ndarray:
        """Each joint's deflection at physical joint values ``q`` (m, n): (m, n), rad or m.

        ``c_j tau_j(q) + b_j sign(tau_j(q)) / 2``: the compliance's give plus half the play, on the side the
        gravity torque pushes."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if not self.kept and not self.kept_backlash:
            return np.zeros_like(q)
        torques = gravity_torques(self.nominal, self.masses, q)
        out = self.values * torques
        if self.backlash is not None:
            out = out + self.backlash * load_side(torques) / 2.0
        return out

    def deflected(self, q) -> np.ndarray:
        """The joint values the arm really takes at ``q`` (m, n)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        return q + self.deflection(q)

    def to_dict(self) -> dict:
        payload = self.masses.payload
        return {"model": "joint deflection = c * gravity torque of the nominal model's masses (rad/(N m))",
                "masses": self.masses.source, "gravity_m_s2": self.masses.gravity.tolist(),
                # the session's [payload] as added to the last link (its frame, m); null: none declared
                "payload": None if payload is None else {"mass_kg": payload[0], "centre_m": payload[1].tolist()},
                "candidates": [j + 1 for j in self.candidates],
                "rms_rigid_m": self.rms_rigid, "rms_m": self.rms,
                "joints": [{"joint": j + 1, "c_rad_per_Nm": float(self.values[j]),
                            "std": float(self.std[j]) if math.isfinite(self.std[j]) else None,
                            "max_deflection_rad": float(self.max_deflection[j]),
                            "rms_without_m": float(self.shares.get(j, self.rms))} for j in self.kept],
                # backlash: joint value += b sign(gravity torque) / 2 (the play taken up by gravity)
                "backlash": [{"joint": j + 1, "b_rad": float(self.backlash[j]),
                              "std": float(self.backlash_std[j]) if math.isfinite(self.backlash_std[j]) else None,
                              "rms_without_m": float(self.backlash_shares.get(j, self.rms))}
                             for j in self.kept_backlash],
                # candidates tested and dropped: what the data said of each (not positive, not significant, too small)
                "dropped": [{"joint": j + 1, "term": term, "value": v,
                             "std": sd if math.isfinite(sd) else None}
                            for (term, j), (v, sd) in sorted(self.dropped.items())
                            if math.isfinite(v)]}


def implausible_deflections(compliance) -> list[str]:
    """Warnings for kept compliances that deflect their joint beyond ``PLAUSIBLE_DEFLECTION``, and for kept steps
    against the load (a negative backlash): each term predicts (it was kept by its significance) but fits another
    load-dependent effect than the joint's give or play."""
    if compliance is None:
        return []
    soft = [f"joint {j + 1}: the identified compliance deflects it by up to "
            f"{math.degrees(compliance.max_deflection[j]):.2f} deg, more than a joint's gears and bearings give "
            f"(< {math.degrees(PLAUSIBLE_DEFLECTION):.1f} deg): it fits another effect that follows the gravity "
            "load (the tool's or a cable's real mass, a link bending); it predicts, it is no stiffness"
            for j in compliance.kept if compliance.max_deflection[j] > PLAUSIBLE_DEFLECTION]
    def evidence(j):
        """How many frames fix the step: those on the rarer side of the load (the rest only shift the offset)."""
        if j not in compliance.backlash_sides:
            return ""
        below, above = compliance.backlash_sides[j]
        side, count = ("positive", above) if above <= below else ("negative", below)
        return f", fixed by the {count} of {below + above} frames whose modelled load is {side}"

    against = [f"joint {j + 1}: a step of {math.degrees(compliance.backlash[j]):.2f} deg where its modelled gravity "
               f"torque changes sign, against the load{evidence(j)}: no gear's play (the load takes that up on its own "
               "side); it fits another effect that changes with the load's sign (the approach direction holding the "
               "joint by friction, a servo's dead band, a centre of mass on the other side of the axis than the "
               "nominal model's); it predicts, it is no play"
               for j in compliance.kept_backlash if compliance.backlash[j] < 0]
    return soft + against


def payload_note(compliance, payload) -> list[str]:
    """A kept compliance with no declared payload: its torques hold the arm's own masses only (said once)."""
    if compliance is None or payload is not None:
        return []
    return ["joint compliance identified from the arm's own masses only: if it carried a tool or a load during the "
            "session, declare it ([payload] mass and centre in session.toml); an undeclared load is absorbed into "
            "wrong compliances that fit the session and mispredict elsewhere (simulated R-2000iC with 100 kg "
            "undeclared: 2.4 mm at random poses, 0.013 mm declared)"]


def _shown_torques(nominal: SerialChain, torques: np.ndarray, frames_pinned: np.ndarray, moving: np.ndarray):
    """(joint, its torques over the frames that can show its deflection) for every revolute joint.

    A frame shows joint j's deflection unless j is that frame's free (unpinned) angle, which absorbs it.
    """
    for j, joint in enumerate(nominal.joints):
        if joint.kind == REVOLUTE:
            yield j, torques[frames_pinned | (moving != j), j]


def candidates(nominal: SerialChain, torques: np.ndarray, frames_pinned: np.ndarray, moving: np.ndarray) -> list[int]:
    """Joints whose torque spans more than ``MIN_TORQUE_SPAN`` over the frames that can show it."""
    return [j for j, tau in _shown_torques(nominal, torques, frames_pinned, moving)
            if tau.size >= 2 and float(np.ptp(tau)) > MIN_TORQUE_SPAN]


def backlash_candidates(nominal: SerialChain, torques: np.ndarray, frames_pinned: np.ndarray, moving: np.ndarray) -> list[int]:
    """Joints whose gravity torque spans more than ``MIN_TORQUE_SPAN`` and changes sign over the frames that can
    show it (two frames at least each side, beyond ``SIDE_TORQUE``): only there does the play show, as a step where
    the load crosses zero. The span is the compliance's rule; the frames on the rarer side may be few (TIAGo's
    joint 7 takes 0.27 and 0.83 N m in 2 of 37 postures, -0.6 to -1.6 N m in the rest, and its step is found)."""
    return [j for j, tau in _shown_torques(nominal, torques, frames_pinned, moving)
            if tau.size >= 4 and float(np.ptp(tau)) > MIN_TORQUE_SPAN
            and (tau > SIDE_TORQUE).sum() >= 2 and (tau < -SIDE_TORQUE).sum() >= 2]


def sweep_outliers(residual: np.ndarray, finite: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Samples (F, M) whose residual (F, M, 3) lies beyond :data:`~calibrate.estimation.robust.THRESHOLD`
    robust sigmas of the same marker's samples in the same sweep (``groups`` (F,) names the sweep)."""
    found = np.zeros(finite.shape, dtype=bool)
    for g in np.unique(groups):
        rows = np.flatnonzero(groups == g)
        for m in range(finite.shape[1]):
            found[rows, m] = outliers(residual[rows, m], finite[rows, m])
    return found


def term_regressors(torques: np.ndarray) -> np.ndarray:
    """The regressors of every joint's terms at gravity torques ``torques`` (F, n): (F, 2n), columns 0..n-1 those
    of the compliances c_j (``tau_j``), n..2n-1 those of the backlashes b_j (``load_side(tau_j) / 2``)."""
    return np.hstack([torques, load_side(torques) / 2.0])


def difference_step(regressor: np.ndarray) -> float:
    """A term's finite-difference step: the one that deflects its joint by 1e-4 rad at its largest regressor."""
    return 1e-4 / max(float(np.abs(regressor).max()), 1e-9)


def identify_compliance(refit, frames, nominal: SerialChain, masses: LinkMasses, start=None):
    """The supported compliances and the refinement with them, or (None, None) when the data support none.

    ``refit(frames, start, held)`` runs the session-wide least squares on a :class:`FrameSet` (no
    assumption tests, no outlier judgement) from ``start`` (a refinement or None) with the samples
    ``held`` (F, M) left out, and returns its refinement. The earlier stages judged outliers by a
    rigid model, and the session-wide robust judgement measures every sweep by the median of all:
    where the arm deflects both leave out the samples that show it most (a shoulder sweep's end
    stops, a forearm marker all along), and the deflection could never be found. Here each sweep's
    samples of a marker are judged against their own spread (:func:`sweep_outliers`), from all
    finite samples (spikes are gone before any fit) at the rigid fit, again once the screening's
    step has deflected the frames, and again when the kept compliances have moved the set.
    """
    torques = gravity_torques(nominal, masses, frames.configurations)
    n = nominal.n_joints
    shows = frames.pinned | (frames.moving < 0)
    # the parameters: c_j (columns 0..n-1, regressor tau_j) and b_j (n..2n-1, regressor sign(tau_j) / 2)
    regressors = term_regressors(torques)
    pool = candidates(nominal, torques, shows, frames.moving) + [
        n + j for j in backlash_candidates(nominal, torques, shows, frames.moving)]
    if not pool:
        return None, None

    def bend(p):
        return p[:n] * torques + p[n:] * regressors[:, n:]

    finite = np.isfinite(frames.observations).all(axis=2)
    first = np.zeros_like(finite)
    if start is not None and getattr(start, "residual", None) is not None and start.residual.shape[:2] == finite.shape:
        first = sweep_outliers(start.residual, finite, frames.groups)     # the rigid fit's residual judged per sweep
    state = {"start": start, "held": first, "current": None}

    def run(c):
        deflected = replace(frames, configurations=frames.configurations + bend(c))
        refinement = refit(deflected, state["start"], state["held"])
        return refinement, refinement.residual[refinement.used].ravel()

    def judge(c):
        """Judge the outliers afresh with the frames deflected by ``c`` and hold them from then on.

        Each sweep's samples of each marker against their own robust noise (:func:`sweep_outliers`):
        a sweep whose deflection the model misses yet is judged by its own spread, not by the quiet sweeps'."""
        deflected = replace(frames, configurations=frames.configurations + bend(c))
        before, held = state["held"], state["held"]
        state["current"] = None
        for _ in range(JUDGE_ROUNDS):
            refinement = refit(deflected, state["start"], held)
            state["start"] = refinement
            judged = sweep_outliers(refinement.residual, finite, frames.groups)
            if np.array_equal(judged, held):
                state["current"] = refinement          # the fit over exactly the held set: no need to repeat it
                break
            held = judged
        state["held"] = held
        return not np.array_equal(held, before)

    def differences(c, r0, active):
        """The residual's Jacobian in the ``active`` parameters at ``c`` (``r0`` its residual), one refit each,
        each step deflecting its joint by 1e-4 rad at the largest regressor."""
        jacobian = np.empty((r0.size, len(active)))
        for column, j in enumerate(active):
            step = difference_step(regressors[:, j])
            trial = c.copy()
            trial[j] += step
            jacobian[:, column] = (run(trial)[1] - r0) / step
        return jacobian

    def fit(active, c):
        c = c.copy()
        c[[j for j in range(2 * n) if j not in active]] = 0.0
        for _ in range(STEPS):
            base, r0 = run(c)
            state["start"] = base
            jacobian = differences(c, r0, active)
            delta = np.linalg.lstsq(jacobian, -r0, rcond=None)[0]
            c[active] += delta
            scale = np.sqrt(np.maximum(np.diag(np.linalg.pinv(jacobian.T @ jacobian)), 0.0))
            if np.all(np.abs(delta) < 1e-3 * np.maximum(scale, 1e-300)):
                break
        refinement, r = run(c)
        state["start"] = refinement
        dof = max(r.size - (refinement.covariance.shape[0] if refinement.covariance is not None else 0) - len(active), 1)
        variance = refinement.correlation_factor * float(r @ r) / dof
        information = jacobian.T @ jacobian
        try:
            covariance = variance * np.linalg.inv(information)
        except np.linalg.LinAlgError:
            covariance = np.full((len(active), len(active)), np.inf)
        std = np.full(2 * n, np.nan)
        std[active] = np.sqrt(np.maximum(np.diag(covariance), 0.0))
        return c, std, refinement, math.sqrt(float(r @ r) / max(refinement.samples, 1))

    judge(np.zeros(2 * n))
    if state["current"] is not None:
        rigid = state["current"]
        r = rigid.residual[rigid.used].ravel()
    else:
        rigid, r = run(np.zeros(2 * n))
    state["start"] = rigid
    rms_rigid = math.sqrt(float(r @ r) / max(rigid.samples, 1))
    # the screening: one Gauss-Newton step from the rigid fit predicts the cost the candidates together remove
    # (the residuals are nearly linear in c); when no more than noise would, none can pass its own test
    active = list(pool)
    jacobian = differences(np.zeros(2 * n), r, active)
    delta = np.linalg.lstsq(jacobian, -r, rcond=None)[0]
    after = r + jacobian @ delta
    dof = max(r.size - (rigid.covariance.shape[0] if rigid.covariance is not None else 0) - len(active), 1)
    variance = rigid.correlation_factor * float(after @ after) / dof
    if not float(r @ r - after @ after) > WALD * variance:    # all candidates together explain no more than noise
        return None, None
    c = np.zeros(2 * n)
    c[active] = np.where(np.array(active) >= n, delta, np.maximum(delta, 0.0))   # a step may be of either sign
    judge(c)
    rigid, r = run(np.zeros(2 * n))       # the rigid fit again, over the samples the rest uses
    rms_rigid = math.sqrt(float(r @ r) / max(rigid.samples, 1))
    state["start"] = None
    dropped = {}
    while active:
        c, std, refinement, rms = fit(active, c)
        size = np.abs(c[active, None] * regressors[:, active].T).max(axis=1)
        # a joint does not stiffen against its load: such a compliance fits something else. A step at the load's
        # sign change may be of either sign (the module's docstring): a negative one is kept, and said to be no play
        plausible = (c[active] > 0) | (np.array(active) >= n)
        score = np.where((size > MIN_DEFLECTION) & plausible, (c[active] / std[active]) ** 2, 0.0)
        score = np.where(np.isfinite(score), score, 0.0)
        worst = int(np.argmin(score))
        if score[worst] > WALD:
            break
        j = active.pop(worst)
        dropped[j] = (float(c[j]), float(std[j]))     # what the data said of it when it was dropped
    if not active:
        return None, None
    if judge(c):                          # the kept deflection moved the outlier set: the rest over the new one
        rigid, r = run(np.zeros(2 * n))
        rms_rigid = math.sqrt(float(r @ r) / max(rigid.samples, 1))
    shares = {}
    for j in active:
        others = [k for k in active if k != j]
        if others:
            shares[j] = fit(others, c)[3]
        else:
            shares[j] = rms_rigid
    c, std, refinement, rms = fit(active, c)
    chosen = np.isin(np.arange(2 * n), active)
    values, play = np.where(chosen, c, 0.0)[:n], np.where(chosen, c, 0.0)[n:]
    spread = np.where(chosen, std, np.nan)
    result = Compliance(values=values, std=spread[:n], kept=tuple(j for j in active if j < n),
                        candidates=tuple(j for j in pool if j < n), shares={j: v for j, v in shares.items() if j < n},
                        rms_rigid=rms_rigid, rms=rms, max_deflection=np.abs(values * torques).max(axis=0),
                        nominal=nominal, masses=masses, backlash=play, backlash_std=spread[n:],
                        kept_backlash=tuple(j - n for j in active if j >= n),
                        backlash_shares={j - n: v for j, v in shares.items() if j >= n},
                        backlash_sides={j: (int((tau < -SIDE_TORQUE).sum()), int((tau > SIDE_TORQUE).sum()))
                                        for j, tau in _shown_torques(nominal, torques, shows, frames.moving)
                                        if n + j in active},
                        dropped={("c" if j < n else "b", j % n): value for j, value in dropped.items()})
    return result, refinement


def refine_with_compliance(inputs, nominal, masses, options, geometric, payload=None):
    """The compliances the session supports and the refinement with them (:mod:`calibrate.arm.compliance`).

    Returns (Compliance or None, refinement, warnings): the geometric refinement when no compliance is
    supported or the test fails numerically (said); the warnings of implausible deflections and of an
    undeclared ``payload`` (the session's, or None).
    """
    try:
        compliance, refinement = _with_compliance(inputs, nominal, masses, options, geometric)
    except np.linalg.LinAlgError as exc:        # a numerical failure of the test is no calibration's end
        return None, geometric, [f"joint compliance not tested: its least squares failed numerically ({exc}); the "
                                 "geometric model is kept"]
    return compliance, refinement, implausible_deflections(compliance) + payload_note(compliance, payload)


def _with_compliance(inputs, nominal, masses, options, geometric):
    from .model import Extras
    from .refine import refine_arm

    def refit_with(extras):
        def refit(frames, start, held):
            """The least squares with the samples ``held`` left out and ``extras`` freed, no outlier judgement, no
            assumption tests."""
            rows, base, local = inputs["rows"], inputs["base"], inputs["local"]
            if start is not None:
                rows, base, local = start.rows, start.base, dict(start.local)
            return refine_arm(rows, base, inputs["fixed"], frames, inputs["marker_links"], local, rejected=held,
                              robust=False, assumptions=False, extras=extras)
        return refit

    def judged(compliance, rejected):
        deflected = replace(inputs["frames"], configurations=compliance.deflected(inputs["frames"].configurations))
        return refine_arm(inputs["rows"], inputs["base"], inputs["fixed"], deflected, inputs["marker_links"],
                          inputs["local"], rejected=rejected, robust=options.robust,
                          assumptions=options.assumptions)      # judged again, over the whole session

    compliance, fitted = identify_compliance(refit_with(Extras()), inputs["frames"], nominal, masses, start=geometric)
    if compliance is None:
        return None, geometric
    refinement = judged(compliance, fitted.rejected)
    if refinement.extras.size:
        # the offsets and shifts the judged model freed (a joint off its home during one sweep, a knocked marker)
        # were not in the selection, where a compliance could take up part of them: a joint 0.2 deg off home
        # during one sweep kept a compliance of 1.3e-5 rad/(N m) on that joint (Panda, 0.02 % of the RMS) that
        # mispredicted the tool by 0.37 mm. The selection again, with those extras freed, on the judged frames; its
        # values (fitted beside the extras) replace the first ones.
        frames = inputs["frames"] if refinement.frames is None else replace(
            inputs["frames"], groups=refinement.frames.groups, group_names=refinement.frames.group_names)
        again, fitted = identify_compliance(refit_with(refinement.extras), frames, nominal, masses, start=refinement)
        if again is None:
            return None, geometric
        compliance, refinement = again, judged(again, fitted.rejected)
    return compliance, refinement


def compliance_from_document(document: dict, path, error=ValueError) -> Compliance | None:
    """The :class:`Compliance` a ``calibration.json`` document carries (None: none), its torques from the
    nominal model the document names (``robot.nominal_source``, relative to the document's folder).

    Raises ``error`` naming ``path`` when the entry is malformed or the nominal's masses cannot be found:
    a reader that went on without them would predict the rigid arm, millimetres off, in silence.
    """
    from pathlib import Path

    from ..errors import ModelError
    from ..kinematics.chain import load_model
    from ..kinematics.gravity import chain_masses
    from .compliance_entry import check_compliance_entry
    from .document import contradiction

    entry = document.get("compliance")
    if entry is None:
        return None
    try:
        source = str(document["robot"]["nominal_source"])
        n = len(document["joints"])
    except (KeyError, TypeError) as exc:
        raise error(f"{path}: robot.nominal_source and joints: missing ({exc!r}); expected the nominal model's "
                    "source and the joints the compliance belongs to") from None
    check_compliance_entry(entry, str(path), n, error=error)
    joints = [(j["joint"] - 1, float(j["c_rad_per_Nm"]), j.get("std")) for j in entry["joints"]]
    plays = [(j["joint"] - 1, float(j["b_rad"]), j.get("std")) for j in entry.get("backlash") or []]
    spec = source.split(":", 1)[1] if source.startswith("example-robot-data:") else source
    try:
        nominal = load_model(spec, base_dir=Path(path).parent)
    except (ModelError, OSError) as exc:
        raise error(f"{path}: compliance: the nominal model {source!r} the torques come from cannot be loaded "
                    f"({exc})") from None
    named = document["robot"].get("nominal")   # (required by the document's reader; a caller may give the source alone)
    if named is not None and nominal.name != named:
        raise error(contradiction(path, source, nominal.name, named))
    masses = chain_masses(nominal)
    if masses is None or nominal.n_joints != n:
        raise error(f"{path}: compliance: the nominal model {source!r} declares no masses for its {n} joints; the "
                    "deflection cannot be computed")
    payload = entry.get("payload")
    if payload:
        masses = masses.with_payload(float(payload["mass_kg"]), np.array(payload["centre_m"], dtype=float))
    def per_joint(entries):
        """(values (n,), std (n,) NaN where none or not a number, the joints) of (joint, value, std) entries."""
        values, spread = np.zeros(n), np.full(n, np.nan)
        for j, value, sd in entries:
            values[j] = value
            spread[j] = float(sd) if isinstance(sd, (int, float)) and not isinstance(sd, bool) else np.nan
        return values, spread, tuple(sorted(j for j, _, _ in entries))

    values, std, kept = per_joint(joints)
    play, play_std, kept_backlash = per_joint(plays)
    return Compliance(backlash=play, backlash_std=play_std, kept_backlash=kept_backlash,
                      values=values, std=std, kept=kept, candidates=kept, shares={},
                      rms_rigid=float(entry.get("rms_rigid_m", math.nan)), rms=float(entry.get("rms_m", math.nan)),
                      max_deflection=np.array([float(next((j_["max_deflection_rad"] for j_ in entry["joints"]
                                                           if int(j_["joint"]) == k + 1), 0.0)) for k in range(n)]),
                      nominal=nominal, masses=masses)


#: fixed-point steps from the joints a deflecting arm must take to the commands that give them
COMMAND_STEPS = 8
UNSETTLED = ("the commands under the calibrated joint deflection did not settle to 1e-10 rad for every row (a backlash "
             "whose gravity torque crosses zero there): the errors after say by how much")


def deflected_by(compliance, q) -> np.ndarray:
    """The joint values an arm of ``compliance`` (None: rigid) takes at ``q`` (m, n)."""
    return np.atleast_2d(np.asarray(q, dtype=float)) if compliance is None else compliance.deflected(q)


def commands_for(compliance, q) -> tuple[np.ndarray, bool]:
    """The commands (m, n) under which the arm deflects to the joint values ``q``, and whether all converged.

    The fixed point ``c = q - deflection(c)``: a deflection a few mdeg in size changes by parts in a
    thousand over it, so each step gains about three digits; a backlash whose torque crosses zero at
    ``q`` may not settle (the row keeps its last command, and the caller says so). None: ``q`` itself."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if compliance is None:
        return q, True
    command = q - compliance.deflection(q)
    for _ in range(COMMAND_STEPS):
        command = q - compliance.deflection(command)
    miss = np.abs(compliance.deflected(command) - q).max(axis=1) if len(q) else np.zeros(0)
    return command, bool(np.all(miss < 1e-10))
