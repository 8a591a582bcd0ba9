"""``calibrate plan``: from a robot and a cell to the plan, its prediction and the naive plan's (issue 25)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import FitError
from . import optimise
from .predict import geometry, with_placement


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A plan with its evidence: its prediction, the naive plan's at the same budget, the search's cost."""

    robot: str
    cell: object
    geo: object
    plan: object                     #: predict.Plan
    prediction: object               #: predict.Prediction
    naive: object                    #: predict.Plan: full-range sweeps, equal frames, 3 markers per link spread
    naive_prediction: object
    evaluations: int
    seconds: float                   #: CPU seconds of the search


def make_plan(robot: str, nominal, cell) -> PlanResult:
    """The greedy plan for ``cell``; :class:`FitError` naming the parameters it leaves undetermined when the budget
    (or the candidates, or the field of view) cannot determine the model."""
    start = time.process_time()
    n = nominal.n_joints
    if cell.frames < n * optimise.MIN_FRAMES:
        swept = cell.frames // optimise.MIN_FRAMES
        frames = tuple(optimise.MIN_FRAMES if j < swept else 0 for j in range(n))
    else:
        frames = None
    geo = geometry(nominal, cell.home, cell.ranges, cell.field_of_view)
    candidates = [np.array([geo.to_link_dh(k + 1, p) for p in points]) for k, points in enumerate(cell.candidates)]
    search = optimise.search_for(geo, candidates, cell)
    naive_choice = optimise.naive_choice(search, per_link=3)
    if frames is not None:
        naive_choice = optimise.Choice(markers=naive_choice.markers, fractions=naive_choice.fractions, frames=frames)
    geo = with_placement(geo, optimise.plan_of(search, naive_choice), cell.readings)
    search = optimise.search_for(geo, candidates, cell)
    naive_prediction = optimise.Evaluator(search)(naive_choice)
    if naive_prediction.undetermined:
        why = (f"the budget of {cell.frames} frames sweeps {sum(1 for f in naive_choice.frames if f)} of {n} joints "
               f"(at least {optimise.MIN_FRAMES} frames each)" if frames is not None else "these sweeps and markers")
        names = list(dict.fromkeys(name.rsplit(" ", 1)[0] if name.startswith(("marker ", "base ")) else name
                                   for name in naive_prediction.undetermined))      # a marker's x, y, z: once
        raise FitError(f"{robot}: {why} leave undetermined: {', '.join(names)}")
    choice, prediction, count = optimise.greedy(search, optimise.naive_choice(search))
    return PlanResult(robot=robot, cell=cell, geo=geo, plan=optimise.plan_of(search, choice), prediction=prediction,
                      naive=optimise.plan_of(search, naive_choice), naive_prediction=naive_prediction,
                      evaluations=count, seconds=time.process_time() - start)
