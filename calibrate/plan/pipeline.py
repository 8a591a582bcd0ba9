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
    without_poses: object = None     #: predict.Prediction of the plan's sweeps alone (None: the plan has no poses)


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
    if cell.poses:                   # before any search: a refusal costs nothing
        pose_candidates = visible_candidates(geo, cell.pose_candidates)
        if len(pose_candidates) < cell.poses:
            raise FitError(f"{robot}: budget.poses: {cell.poses} poses, but only {len(pose_candidates)} of the "
                           f"{len(cell.pose_candidates)} poses.candidates show the TCP within the field of view")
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
    plan, naive, without = optimise.plan_of(search, choice), optimise.plan_of(search, naive_choice), None
    if cell.poses:
        without = prediction
        plan, prediction, evaluations = with_poses(geo, search, plan, choice, pose_candidates, cell.poses)
        naive, naive_prediction, _ = with_poses(geo, search, naive, naive_choice, pose_candidates, cell.poses,
                                                chosen=tuple(range(cell.poses)))      # random poses: the first drawn
        count += evaluations
    return PlanResult(robot=robot, cell=cell, geo=geo, plan=plan, prediction=prediction, naive=naive,
                      naive_prediction=naive_prediction, evaluations=count, seconds=time.process_time() - start,
                      without_poses=without)


def visible_candidates(geo, candidates: np.ndarray) -> np.ndarray:
    """The candidate configurations whose tool point is within the field of view (all without one)."""
    if geo.base_box is None:
        return candidates
    tcp = geo.chain.tool_pose(candidates)[:, :3, 3]
    low, high = geo.base_box
    return candidates[((tcp >= low) & (tcp <= high)).all(axis=1)]


def with_poses(geo, search, plan, choice, candidates, count, chosen=None):
    """``plan`` with ``count`` static poses among ``candidates`` (chosen by :func:`calibrate.plan.poses.select_poses`,
    or the indices ``chosen``): (plan, prediction, evaluations)."""
    from dataclasses import replace

    from .poses import candidate_informations, criterion_for, select_poses
    from .predict import combine, sweep_information, sweeps_information

    labels, links, local = plan.labelled(geo)
    infos = [sweep_information(geo, j, plan.ends[j], links, local, search.readings, plan.start(geo, j)) if plan.frames[j]
             else 0.0 for j in range(geo.n)]
    pose_infos = candidate_informations(geo, candidates, links, local)
    evaluations = 0
    if chosen is None:
        criterion = criterion_for(geo, sweeps_information(infos, choice.frames), labels, search.sigma, search.weight)
        chosen, _, evaluations = select_poses(criterion, pose_infos, count)
    planned = replace(plan, poses=tuple(tuple(float(v) for v in candidates[i]) for i in chosen))
    prediction = combine(geo, infos, plan.frames, labels, search.sigma, search.weight, pose_infos[list(chosen)].sum(axis=0))
    return planned, prediction, evaluations
