"""Choosing a plan: greedy exchange over the candidates, minimising the predicted TCP error (issue 25).

The criterion is the predicted RMS over the working poses of the TCP's standard deviation
(:func:`calibrate.plan.predict.combine`: sqrt of the mean of trace(cov) of the tool point), the
accuracy that matters at the user's poses (the test-pose criterion of Klimchik and Pashkevich)
rather than a determinant. The variables: which ``markers_per_link`` candidates each link carries, each
sweep's range (a fraction of the way from home to the farther cell limit, or the whole range the cell allows:
:data:`RANGES`), and how the
budget's frames are split across the sweeps (chunks of an eighth of an equal share, every sweep at least
:data:`MIN_FRAMES`). From the naive plan (every sweep over its whole range, equal frames, markers spread
by farthest-point selection), passes of exchange: every chosen marker against every unchosen candidate of
its link, every sweep's range, every move of a chunk of frames from one sweep to another; each change kept
when it lowers the criterion, until a pass changes nothing or :data:`MAX_PASSES`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

from ..estimation.threads import one_blas_thread
from .predict import Plan, Prediction, combine, farther_ends, sweep_information, tool_weight, whole_ranges

FRACTIONS = (0.25, 0.5, 0.75, 1.0)
#: a sweep's range options: from home a fraction of the way to the farther limit, or (the last) the whole range
#: the cell allows within ``max_sweep`` (:func:`calibrate.plan.predict.whole_ranges`)
RANGES = FRACTIONS + ("whole",)
WHOLE = len(RANGES) - 1
#: the fewest frames a sweep may have (the simulator's and a circle fit's floor)
MIN_FRAMES = 20
MAX_PASSES = 1


@dataclass(frozen=True, eq=False)
class Search:
    """What a search is over: the geometry, per link its candidates (DH link frame, m), the cell's numbers."""

    geo: object
    candidates: tuple                #: per link 1..n, (k, 3)
    per_link: int
    frames: int                      #: the budget
    sigma: float
    weight: np.ndarray               #: predict.tool_weight at the working poses
    max_sweep: float
    readings: bool = False


@dataclass(frozen=True, eq=False)
class Choice:
    """A point of the search: chosen candidate indices per link, a fraction index per joint, frames per joint."""

    markers: tuple                   #: per link, a tuple of candidate indices
    fractions: tuple                 #: per joint, an index into RANGES
    frames: tuple


def search_for(geo, candidates, cell) -> Search:
    return Search(geo=geo, candidates=tuple(np.asarray(c, dtype=float) for c in candidates), per_link=cell.markers_per_link,
                  frames=cell.frames, sigma=cell.noise, weight=tool_weight(geo, cell.working), max_sweep=cell.max_sweep,
                  readings=cell.readings)


def plan_of(search: Search, choice: Choice) -> Plan:
    geo = search.geo
    home, far = geo.home, farther_ends(geo, search.max_sweep)
    first, last = whole_ranges(geo, search.max_sweep)
    starts = tuple(float(first[j] if f == WHOLE else home[j]) for j, f in enumerate(choice.fractions))
    ends = tuple(float(last[j] if f == WHOLE else home[j] + FRACTIONS[f] * (far[j] - home[j]))
                 for j, f in enumerate(choice.fractions))
    markers = tuple((f"L{k + 1}_{chr(ord('A') + s)}", k + 1, tuple(search.candidates[k][i].tolist()))
                    for k, chosen in enumerate(choice.markers) for s, i in enumerate(chosen))
    return Plan(ends=ends, frames=tuple(int(f) for f in choice.frames), markers=markers, starts=starts)


class Evaluator:
    """The criterion of choices, with each sweep's information cached by (joint, fraction, markers)."""

    def __init__(self, search: Search):
        self.search, self.cache, self.count = search, {}, 0

    def __call__(self, choice: Choice) -> Prediction:
        plan = plan_of(self.search, choice)
        labels, links, local = plan.labelled(self.search.geo)
        infos = []
        for j, f in enumerate(choice.fractions):
            key = (j, f, choice.markers)
            if key not in self.cache:
                self.cache[key] = sweep_information(self.search.geo, j, plan.ends[j], links, local, self.search.readings,
                                                    plan.starts[j])
            infos.append(self.cache[key])
        self.count += 1
        return combine(self.search.geo, infos, choice.frames, labels, self.search.sigma, self.search.weight)


def spread(points: np.ndarray, count: int) -> tuple:
    """Farthest-point selection: the candidate farthest from the link origin, then each next farthest from the chosen
    (how one spreads markers by hand)."""
    chosen = [int(np.argmax(np.linalg.norm(points, axis=1)))]
    while len(chosen) < min(count, len(points)):
        distance = np.min(np.linalg.norm(points[:, None] - points[chosen][None], axis=2), axis=1)
        chosen.append(int(np.argmax(distance)))
    return tuple(sorted(chosen))


def equal_frames(total: int, n: int) -> tuple:
    share, rest = divmod(total, n)
    return tuple(share + (1 if j < rest else 0) for j in range(n))


def naive_choice(search: Search, per_link: int | None = None) -> Choice:
    """Full-range sweeps, equal frames, ``per_link`` markers per link spread by farthest-point selection."""
    n = search.geo.n
    count = search.per_link if per_link is None else per_link
    return Choice(markers=tuple(spread(c, count) for c in search.candidates), fractions=(WHOLE,) * n,
                  frames=equal_frames(search.frames, n))


def greedy(search: Search, start: Choice | None = None, *, move_frames: bool = True) -> tuple[Choice, Prediction, int]:
    """Greedy exchange from ``start`` (default the naive plan); returns the choice, its prediction, evaluations.
    ``move_frames=False`` keeps the start's frames (to compare with :func:`exhaustive`)."""
    with one_blas_thread():          # small matrices: a threaded BLAS spends its time synchronising
        return _greedy(search, start, move_frames)


def _greedy(search: Search, start: Choice | None, move_frames: bool) -> tuple[Choice, Prediction, int]:
    evaluate = Evaluator(search)
    best = naive_choice(search) if start is None else start
    score = evaluate(best)
    n = search.geo.n
    chunk = max(1, search.frames // (8 * n))
    for _ in range(MAX_PASSES):
        improved = False
        neighbours = []
        for k, chosen in enumerate(best.markers):
            for s in range(len(chosen)):
                for c in range(len(search.candidates[k])):
                    if c not in chosen:
                        neighbours.append(("marker", k, s, c))
        neighbours += [("fraction", j, f) for j in range(n) for f in range(len(RANGES))]
        neighbours += [("frames", a, b) for a in range(n) for b in range(n) if a != b and move_frames]
        for move in neighbours:
            candidate = _apply(best, move, chunk)
            if candidate is None:
                continue
            prediction = evaluate(candidate)
            if prediction.tcp_rms_std < score.tcp_rms_std * (1 - 1e-9):
                best, score, improved = candidate, prediction, True
        if not improved:
            break
    return best, score, evaluate.count


def _apply(choice: Choice, move, chunk: int) -> Choice | None:
    kind = move[0]
    if kind == "marker":
        _, k, s, c = move
        if c in choice.markers[k]:
            return None
        chosen = list(choice.markers[k])
        chosen[s] = c
        markers = list(choice.markers)
        markers[k] = tuple(sorted(chosen))
        return replace(choice, markers=tuple(markers))
    if kind == "fraction":
        _, j, f = move
        if choice.fractions[j] == f:
            return None
        fractions = list(choice.fractions)
        fractions[j] = f
        return replace(choice, fractions=tuple(fractions))
    _, a, b = move
    frames = list(choice.frames)
    if frames[a] - chunk < MIN_FRAMES:
        return None
    frames[a] -= chunk
    frames[b] += chunk
    return replace(choice, frames=tuple(frames))


def exhaustive(search: Search, frames: tuple | None = None) -> tuple[Choice, Prediction, int]:
    """Every marker choice and every fraction at fixed frames (default equal): the optimum greedy is measured
    against on small cases (the count of choices grows as C(k, m)^n 5^n)."""
    with one_blas_thread():
        return _exhaustive(search, frames)


def _exhaustive(search: Search, frames) -> tuple[Choice, Prediction, int]:
    evaluate = Evaluator(search)
    n = search.geo.n
    frames = equal_frames(search.frames, n) if frames is None else frames
    per_link = [list(itertools.combinations(range(len(c)), min(search.per_link, len(c)))) for c in search.candidates]
    best, score = None, None
    for markers in itertools.product(*per_link):
        for fractions in itertools.product(range(len(RANGES)), repeat=n):
            choice = Choice(markers=tuple(markers), fractions=tuple(fractions), frames=frames)
            prediction = evaluate(choice)
            if score is None or prediction.tcp_rms_std < score.tcp_rms_std:
                best, score = choice, prediction
    return best, score, evaluate.count
