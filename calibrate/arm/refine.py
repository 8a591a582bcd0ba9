"""Session-wide maximum-likelihood refinement of an arm calibration.

The per-sweep fits ignore what the sweeps share: every sweep starts from the same home
configuration, so each marker sits at one point of its link in all of them. This module fits
everything at once over all samples of all sweeps (and static poses) with the session model of
:mod:`calibrate.arm.model`:

- the identified DH/Hayati parameters (the same rows and conventions as the closed form; the
  gauge parameters stay fixed) and the base pose,
- each marker's position in its link frame,
- the joint angle of every frame (the first frame of each sweep is its start reading; frames
  with readings are pinned to them),
- where the data demand it (:mod:`calibrate.arm.assumptions`), a joint's offset during another
  joint's sweep and a knocked marker's per-sweep position,

by Levenberg-Marquardt from the closed-form solution. The per-frame angles enter only their own
frame, so they are eliminated by a Schur complement. Samples whose residual no Gaussian noise at
the fit's own level explains are rejected and the fit repeated (:mod:`calibrate.estimation.robust`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..estimation.noise import correlation_factor
from ..estimation.robust import outliers
from ..estimation.schur import minimise
from ..kinematics.chain import DHRow
from .assumptions import _Sums, test_extras
from .knocks import extras_after_split, knocked_within, split_group
from .model import Extras, FrameSet, Parameters, SessionModel, rows_with, spreads_of
from .normal import normal_equations
from .residual import residual_of


@dataclass(frozen=True, eq=False)
class Refinement:
    """The result of :func:`refine_arm`.

    Attributes
    ----------
    rows : tuple of DHRow
    base : ndarray, shape (4, 4)
    local : dict
        Marker label -> position in its link frame, m (shared by every group).
    std : list of dict
        Per row and parameter, the standard deviation (None for fixed parameters).
    rms : float
        RMS of the 3D residuals over the samples used, m.
    initial_rms : float
    iterations : int
    converged : bool
    samples : int
        Samples used (finite and not rejected).
    covariance : ndarray, shape (G, G) or None
        Base (rotation 3, translation 3), free rows, extras, markers (3 each).
    free : tuple
        The (row, key) pairs of the free row parameters, in order.
    labels : tuple
        Marker labels, in the order of their 3 columns each.
    correlation_factor : float
        Variance inflation for correlated samples (>= 1).
    angles : ndarray, shape (F,)
        Each frame's angle of its moving joint (rad or m).
    residual : ndarray, shape (F, M, 3)
        Observed minus predicted for every finite sample (0 where missing), m.
    used : ndarray of bool, shape (F, M)
        Samples the fit used; ``rejected`` those it left out as outliers.
    rejected : ndarray of bool, shape (F, M)
    pinned : ndarray of bool, shape (F,)
        Frames whose angle was fixed (a reading or a sweep's first frame).
    extras : Extras
        The per-group offsets and marker shifts the data demanded.
    offsets : dict
        (group, joint) -> (value, std) in rad or m.
    shifts : dict
        (label, first group) -> (vector (3,), std (3,)) in the link frame, m: the marker sits there
        from that group on.
    tests : tuple of dict
        Every extra the assumption tests flagged, with its statistic (see :mod:`.assumptions`).
    tested : bool
        The assumption tests ran on the returned model and its final outlier set and flagged nothing
        more (always True when they were not asked for); False when the rounds ran out first.
    rounds : int
        Rounds of fit, outlier judgement and assumption tests used.
    frames : FrameSet
        The frames the result describes: the input's, or with a group split where a marker was knocked in
        the middle of it (:mod:`calibrate.arm.knocks`; the group numbers of ``offsets`` and ``shifts`` are
        these frames').
    """

    rows: tuple[DHRow, ...]
    base: np.ndarray
    local: dict
    std: list
    rms: float
    initial_rms: float
    iterations: int
    converged: bool
    samples: int
    covariance: np.ndarray | None = None
    free: tuple = ()
    labels: tuple = ()
    correlation_factor: float = 1.0
    angles: np.ndarray | None = None
    residual: np.ndarray | None = None
    used: np.ndarray | None = None
    rejected: np.ndarray | None = None
    pinned: np.ndarray | None = None
    extras: Extras = field(default_factory=Extras)
    offsets: dict = field(default_factory=dict)
    shifts: dict = field(default_factory=dict)
    tests: tuple = ()
    tested: bool = True
    rounds: int = 1
    frames: FrameSet | None = None      #: the frames fitted: the input's, or with a sweep split at a knock

    def block(self, name: str) -> slice:
        """Columns of ``covariance``: "base", "rows", "extras" or a marker label."""
        k_rows = 6 + len(self.free)
        k = k_rows + self.extras.size
        if name == "base":
            return slice(0, 6)
        if name == "rows":
            return slice(6, k_rows)
        if name == "extras":
            return slice(k_rows, k)
        m = self.labels.index(name)
        return slice(k + 3 * m, k + 3 * m + 3)


#: the refinement stops once the cost decrease still to come is estimated below this, in units of the
#: noise variance (chi-square): the parameters are then within a few hundredths of a standard deviation
#: of the optimum
CHI2_REMAINING = 1e-3


def solve(model: SessionModel, p: Parameters, mask: np.ndarray, *, max_iterations: int = 30, block_frames: int = 2048,
          collect: bool = False, start=None):
    """Levenberg-Marquardt over the ``mask`` samples from ``p``: (p, cost, residual, system, iterations, converged).

    Each iteration costs a pass over every sample, so it stops as soon as the decrease still to
    come is negligible: with ``r`` the ratio of the last two decreases (Gauss-Newton converges
    about linearly with that rate where residuals are not small), the rest is about
    ``decrease * r / (1 - r)``; below :data:`CHI2_REMAINING` noise variances it stops. The old
    test (a decrease below 1e-10 of the cost) still ends a fit that converges to rounding
    (noise-free data), where the variance estimate is zero. With ``collect``, the linearisations
    after the first also gather what :func:`test_extras` needs (``system.sums``). ``start``, when
    given, is a list holding ``residual_of(model, p, block_frames, mask)`` (not computed again); it
    is emptied when taken, so the residual is not held once the solver has moved on.
    """
    dof = max(3 * int(mask.sum()) - model.G - int(np.count_nonzero(~model.frames.pinned)), 1)
    decreases = []

    def evaluate(state):
        if start and state is p:                       # ``start``: [(residual, cost)] of ``p``, already computed
            residual, cost = start.pop()
            return cost, residual
        residual, cost = residual_of(model, state, block_frames, mask)
        return cost, residual

    def linearise(state, residual):
        # from the second iteration on a linearisation may be the last: it then also gathers the
        # assumption tests' sums (the score test on the last linearisation is the test at the
        # linearised optimum, so no further pass over the samples is needed for it)
        sums = _Sums(model, mask) if collect and decreases else None
        system = normal_equations(model, state, residual, mask, block_frames, visit=None if sums is None else sums.add)
        system.sums = sums
        return system

    def converged(before, after, dg):
        decrease = before - after
        decreases.append(decrease)
        if decrease <= 1e-10 * after:
            return True
        if len(decreases) < 2 or not after > 0 or decreases[-2] <= 0:
            return False
        rate = decrease / decreases[-2]
        return rate < 0.5 and decrease * rate / (1.0 - rate) <= CHI2_REMAINING * after / dof

    return minimise(p, evaluate, linearise, model.step, damping=1e-4, tries=20, max_iterations=max_iterations,
                    converged=converged)


#: rounds of fit, outlier judgement and assumption tests at most (a knocked marker's outliers can creep for a dozen
#: rounds before the shift is tested; the review's cases settle within 40) ...
MAX_ROUNDS = 40
#: ... and an outlier set that changes by at most this share of its size (or a single sample) has settled: the
#: assumption tests then run on it rather than waiting for a set that moves by a sample a round
SETTLED = 0.01
#: groups split at most where a marker was knocked inside them (:mod:`calibrate.arm.knocks`)
MAX_SPLITS = 3

#: a sweep's samples of one marker left out beyond this share are a model problem, not outliers (issue 29) ...
REJECT_CEILING = 0.25
#: ... unless they lie off the model by more than this (median, m): a wrong session (a mistyped home, another
#: robot) is off by millimetres to centimetres and stays out, for the verdict to fail; a structure the model lacks
#: (joint compliance, backlash, a bending link) by a fraction of a millimetre, and its samples are kept
GROSS = 2e-3


def settled(judged: np.ndarray, found: np.ndarray) -> bool:
    """Whether an outlier set ``judged`` differs from the last one, ``found``, by at most ``SETTLED`` of its size
    (or a single sample): the assumption tests then run on the set as it is."""
    moved = int(np.count_nonzero(judged != found))
    return moved <= max(SETTLED * max(int(judged.sum()), int(found.sum())), 1.0)


def with_ceiling(judged: np.ndarray, residual: np.ndarray, finite: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """``judged`` (F, M) with a sweep's samples kept where more than ``REJECT_CEILING`` of several markers'
    samples were judged outliers yet lie within ``GROSS`` of the model (median): leaving out half a sweep's
    end stops because the rigid model misses their deflection would bias what is left and hide the effect.
    A structure of the arm moves every marker beyond the joint; one marker alone over the ceiling is that
    marker's fault (knocked, on another link, mislabelled) and stays out, for the verdict to name."""
    judged = judged.copy()
    norms = np.sqrt(np.einsum("fmc,fmc->fm", residual, residual))
    for g in np.unique(groups):
        rows = np.flatnonzero(groups == g)
        seen = finite[rows].sum(axis=0)
        left = judged[rows].sum(axis=0)
        over = [m for m in np.flatnonzero(left > REJECT_CEILING * np.maximum(seen, 1))
                if np.median(norms[rows[judged[rows, m]], m]) <= GROSS]
        if len(over) >= 2:
            judged[np.ix_(rows, over)] = False
    return judged


def refine_arm(rows, base, fixed, frames: FrameSet, marker_links, local, *, rejected=None, robust: bool = True,
               assumptions: bool = True, max_iterations: int = 30, block_frames: int = 2048,
               splits: int | None = None, extras: Extras = Extras()) -> Refinement:
    """Refine rows, base, marker positions and frame angles over every sample.

    Parameters
    ----------
    rows : sequence of DHRow
        Closed-form table (the start); its last row and the ``fixed`` (row, key) pairs stay fixed.
    base : ndarray, shape (4, 4)
        DH frame 0 in the capture frame.
    fixed : set of (int, str)
        Parameters the data cannot determine (gauge, convention).
    frames : FrameSet
        The observations and what is known of each frame's configuration; for frames with a
        moving joint, ``configurations`` holds the start values of the angles.
    marker_links : sequence of int
        Link (1..n) of each marker, in the order of ``local``.
    local : dict
        Label -> initial position in the link frame, in the order of the observations' markers.
    rejected : ndarray of bool, shape (F, M), optional
        Samples left out by earlier stages (spikes, the per-sweep fits' outliers): they start out
        of the fit and are judged again at its end.
    robust : bool
        Reject outliers and repeat until the set of outliers settles (changes by at most ``SETTLED`` of its
        size), at most ``MAX_ROUNDS`` rounds; ``tested`` says whether the assumption tests ran on the end.
    assumptions : bool
        Test the shared-home and fixed-marker assumptions (:mod:`calibrate.arm.assumptions`) and
        free the per-group offsets and marker shifts the data demand.
    block_frames : int
        Frames whose dense Jacobian is held in memory at once (static poses, short sweeps); a
        sweep's pieces are up to :data:`~calibrate.arm.moments.RUN_PIECE_FRAMES` frames.
    splits : int, optional
        Default ``MAX_SPLITS``: groups that may still be split where a marker was knocked inside them (robust, with the
        assumption tests); the refinement then runs again on the split frames.
    extras : Extras
        Offsets and shifts freed from the start (the split's rerun: those already found, renumbered).
    """
    labels = list(local)
    splits = MAX_SPLITS if splits is None else splits
    model = SessionModel(rows, fixed, frames, marker_links, extras)
    p = model.parameters(rows, base, np.array([local[label] for label in labels]), frames.start_angles)
    finite = np.isfinite(frames.observations).all(axis=2)
    found = np.zeros_like(finite) if rejected is None else (np.asarray(rejected, dtype=bool) & finite)
    mask = finite & ~found
    start = [residual_of(model, p, block_frames, mask)]          # the first round's first evaluation too
    initial_cost = start[0][1]
    initial_samples = max(int(mask.sum()), 1)
    iterations, tests, tested, rounds = 0, [], not assumptions, 0
    for _ in range(MAX_ROUNDS):
        rounds += 1
        residual = system = None       # the last round's arrays are free while the next is solved
        p, cost, residual, system, used_iterations, converged = solve(model, p, mask, max_iterations=max_iterations,
                                                                      block_frames=block_frames, collect=assumptions,
                                                                      start=start)
        start = None
        iterations += used_iterations
        changed = False
        if robust:
            judged = with_ceiling(outliers(residual, finite), residual, finite, frames.groups)
            if not settled(judged, found):
                found, mask, changed = judged, finite & ~judged, True
        if not changed and assumptions:
            flagged = test_extras(model, p, residual, mask, system, block_frames=block_frames)
            tested = not flagged
            if flagged:
                extras = model.extras + Extras(tuple(f["key"] for f in flagged if f["kind"] == "offset"),
                                               tuple(f["key"] for f in flagged if f["kind"] == "shift"))
                p = model.widen(p, extras)
                model = model.with_extras(extras)
                tests += flagged
                changed = True
        if not changed:
            break
    else:
        # the last round changed the model or the outlier set: the system must describe what is returned
        residual = system = None
        p, cost, residual, system, used_iterations, converged = solve(model, p, mask, max_iterations=max_iterations,
                                                                      block_frames=block_frames)
        iterations += used_iterations
    if splits > 0 and robust and assumptions:
        knocks = knocked_within(model, p, residual, mask, cost / max(3 * int(mask.sum()) - model.G, 1))
        for marker, group, at in knocks[:2]:      # the split is kept only where it explains the samples better
            trial = refine_arm(rows_with(rows, model.free, p.values), p.base, fixed, split_group(frames, group, at),
                               marker_links, {name: p.points[m].copy() for m, name in enumerate(labels)}, rejected=found,
                               robust=robust, assumptions=assumptions, max_iterations=max_iterations,
                               block_frames=block_frames, splits=splits - 1,
                               extras=extras_after_split(model.extras, marker, group))
            if trial.rms < math.sqrt(cost / max(int(mask.sum()), 1)):
                return trial
    n_samples = int(mask.sum())
    free_angles = int(system.free.sum())
    dof = max(3 * n_samples - model.G - free_angles, 1)
    starts = np.flatnonzero(np.r_[True, frames.groups[1:] != frames.groups[:-1]])
    factor = correlation_factor(residual, mask, starts)      # it reads the mask samples only
    variance = factor * cost / dof
    covariance = _covariance(system.schur, variance)
    diagonal = np.full(model.G, np.nan) if covariance is None else np.diag(covariance)
    std, offsets, shifts = spreads_of(diagonal, model.free, model.extras, labels, len(rows), p.offsets, p.shifts)
    return Refinement(rows=rows_with(rows, model.free, p.values), base=p.base,
                      local={label: p.points[m].copy() for m, label in enumerate(labels)}, std=std,
                      rms=math.sqrt(cost / max(n_samples, 1)), initial_rms=math.sqrt(initial_cost / initial_samples),
                      iterations=iterations, converged=converged, samples=n_samples, covariance=covariance,
                      free=tuple(model.free), labels=tuple(labels), correlation_factor=factor, angles=p.theta.copy(),
                      residual=residual, used=mask, rejected=found, pinned=frames.pinned | (frames.moving < 0),
                      extras=model.extras, offsets=offsets, shifts=shifts,
                      tests=tuple(tests), tested=tested, rounds=rounds, frames=frames)


def _covariance(schur: np.ndarray, variance: float) -> np.ndarray | None:
    """``variance * inv(schur)`` over the parameters the data determine; NaN for the others.

    A parameter without information (a marker whose every sample was rejected) is left out of the
    inverse rather than making it fail; None when the rest is singular too.
    """
    determined = np.diag(schur) > 1e-12 * max(float(np.max(np.diag(schur))), 1e-300)
    covariance = np.full(schur.shape, np.nan)
    try:
        block = variance * np.linalg.inv(schur[np.ix_(determined, determined)])
    except np.linalg.LinAlgError:
        return None
    if not np.isfinite(block).all():
        return None
    covariance[np.ix_(determined, determined)] = block
    np.fill_diagonal(covariance, np.where(determined, np.maximum(np.diag(covariance), 0.0), np.nan))
    return covariance


def information(rows, base, fixed, frames: FrameSet, marker_links, local: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The session model's Fisher information (unit noise) at given parameters, the frame angles eliminated.

    The Cramér-Rao bound of the refinement's parameters (base, free rows, markers) is
    ``sigma**2 * inv(information(...))`` evaluated at the truth.
    """
    model = SessionModel(rows, fixed, frames, marker_links)
    p = model.parameters(rows, base, local, theta)
    mask = np.isfinite(frames.observations).all(axis=2)
    return normal_equations(model, p, np.zeros(frames.observations.shape), mask).schur
