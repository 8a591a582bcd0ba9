"""Choosing a plan's static poses: greedy exchange over random candidate configurations (issue 25).

A static pose is one frame at a configuration whose every joint is read (the encoders), its markers
measured; its angles are not fitted, so its Fisher information is its markers' J^T J and adds to the
sweeps' (:func:`calibrate.plan.predict.pose_information`). The poses are an additional count
(``[budget] poses``): they do not compete with the sweeps' frames, and they are chosen after the sweeps
and markers, with those markers. The criterion is the plan's: the predicted RMS over the working poses of
the TCP standard deviation. The optimiser: forward selection (each next pose the candidate that lowers
the criterion most), then passes of exchange (every chosen pose against every unchosen candidate, a swap
kept when it lowers the criterion) until a pass changes nothing or :data:`MAX_EXCHANGE_PASSES`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..arm.model import free_parameters
from ..estimation.threads import one_blas_thread
from .predict import pose_information

MAX_EXCHANGE_PASSES = 2
POSE_SELECTION = ("forward selection then exchange among random candidate configurations within the cell's ranges, "
                  "after the sweeps and markers, minimising the same criterion; the poses add to the sweeps' frames")


@dataclass(frozen=True, eq=False)
class PoseCriterion:
    """The criterion as a function of the poses' information: sqrt(sigma^2 trace(W C)), C the inverse of the sweeps'
    information ``base`` plus the chosen poses'; ``weight`` (G x G) is the tool weight placed at the base, the free
    rows and the TCP marker's coordinates."""

    base: np.ndarray                 #: G x G, the sweeps' information (unit noise)
    weight: np.ndarray               #: G x G
    sigma: float

    def __call__(self, extra: np.ndarray) -> float:
        try:
            covariance = np.linalg.inv(self.base + extra)
        except np.linalg.LinAlgError:
            return math.inf
        value = float(np.einsum("ij,ji->", self.weight, covariance))
        return math.sqrt(value) * self.sigma if value > 0 and math.isfinite(value) else math.inf


def criterion_for(geo, base: np.ndarray, labels, sigma: float, tool_weight: np.ndarray) -> PoseCriterion:
    """The :class:`PoseCriterion` of a plan whose sweeps give ``base``; ``tool_weight`` is
    :func:`calibrate.plan.predict.tool_weight` at the working poses (base and free rows, then the TCP marker)."""
    k = 6 + len(free_parameters(geo.chain.dh, geo.fixed))
    m = list(labels).index("TCP")
    index = np.r_[np.arange(k), np.arange(k + 3 * m, k + 3 * m + 3)]
    weight = np.zeros_like(base)
    weight[np.ix_(index, index)] = tool_weight
    return PoseCriterion(base=base, weight=weight, sigma=sigma)


def candidate_informations(geo, candidates: np.ndarray, links, local) -> np.ndarray:
    """(K, G, G) each candidate configuration's information as a static pose (unit noise)."""
    return np.stack([pose_information(geo, q[None], links, local) for q in np.asarray(candidates, dtype=float)])


def select_poses(criterion: PoseCriterion, infos: np.ndarray, count: int, start=None) -> tuple[tuple, float, int]:
    """``count`` of the candidates (by index) minimising ``criterion``: forward selection (or ``start``), then
    exchange; returns (sorted indices, criterion, evaluations)."""
    with one_blas_thread():
        return _select(criterion, infos, count, start)


def _select(criterion, infos, count, start):
    evaluations = 0
    chosen = [] if start is None else list(start)
    total = sum((infos[i] for i in chosen), np.zeros_like(criterion.base))
    while len(chosen) < count:
        scores = []
        for c in range(len(infos)):
            scores.append(math.inf if c in chosen else criterion(total + infos[c]))
            evaluations += 1
        best = int(np.argmin(scores))
        chosen.append(best)
        total = total + infos[best]
    score = criterion(total)
    for _ in range(MAX_EXCHANGE_PASSES):
        improved = False
        for s in range(len(chosen)):
            for c in range(len(infos)):
                if c in chosen:
                    continue
                trial = total - infos[chosen[s]] + infos[c]
                value = criterion(trial)
                evaluations += 1
                if value < score * (1 - 1e-9):
                    chosen[s], total, score, improved = c, trial, value, True
        if not improved:
            break
    return tuple(sorted(chosen)), score, evaluations


def exhaustive_poses(criterion: PoseCriterion, infos: np.ndarray, count: int) -> tuple[tuple, float, int]:
    """Every ``count``-subset of the candidates: the optimum :func:`select_poses` is measured against on small cases
    (C(K, count) evaluations)."""
    best, score, evaluations = (), math.inf, 0
    with one_blas_thread():
        for subset in itertools.combinations(range(len(infos)), count):
            value = criterion(infos[list(subset)].sum(axis=0))
            evaluations += 1
            if value < score:
                best, score = subset, value
    return best, score, evaluations


def restarted_poses(criterion: PoseCriterion, infos: np.ndarray, count: int, restarts: int,
                    rng: np.random.Generator) -> tuple[tuple, float, int]:
    """The best of exchange from ``restarts`` random subsets (a stronger optimiser than one forward selection, for
    cases too large for :func:`exhaustive_poses`)."""
    best, score, evaluations = (), math.inf, 0
    for _ in range(restarts):
        start = tuple(rng.choice(len(infos), size=count, replace=False).tolist())
        chosen, value, spent = select_poses(criterion, infos, count, start=start)
        evaluations += spent
        if value < score:
            best, score = chosen, value
    return best, score, evaluations
