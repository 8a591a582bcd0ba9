"""Joint limits kept by the redundancy: a row that converged with joints beyond their ranges is solved again with
them held at the limit they passed.

CLIK reports limits, it does not clip (:func:`~calibrate.ik.clik.solve_ik`). On a redundant task (TIAGo's torso and
seven arm joints for a tool pose: 8 joints, 6 rows) the pseudo-inverse's minimum-norm step may spend a joint near
its range's end (a torso at the top of its travel) where another combination of joints reaches the same target:
held at its limit (its column weighted out of the weighted pseudo-inverse), the others solve the task in the
freedom left. Up to :data:`ROUNDS` rounds, each holding every joint that ended beyond a limit so far. A row is
replaced only when the re-solve converges within every limit; otherwise the first solution stands (its report,
a joint needed beyond its range, is the truer one: a non-redundant task has no freedom to spare).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .clik import CONVERGED, LIMIT, CLIKOptions, IKResult, row_warnings, solve_ik
from .task import as_targets

#: re-solves of a row, each holding the joints found beyond a limit so far
ROUNDS = 3
LIMITED = "need a joint beyond its limit"     #: the end of row_warnings' count of such rows
#: the weight of a held joint in the weighted pseudo-inverse (its column vanishes)
HELD = 1e30


def solve_ik_within_limits(task, targets, start, options: CLIKOptions = CLIKOptions()) -> IKResult:
    """:func:`~calibrate.ik.clik.solve_ik`, then every ``limit`` row of a redundant task solved again with the joints
    beyond their ranges held at their limits (see the module docstring). Same shapes and result type."""
    result = solve_ik(task, targets, start, options)
    rows = [r for r, status in enumerate(result.status) if status == LIMIT]
    if not rows or task.redundancy <= 0 or options.method == "transpose":
        return result
    targets = np.broadcast_to(as_targets(targets), (len(result.q), 4, 4))
    limits = task.chain.limits
    base = np.ones(task.n_joints) if options.weights is None else np.asarray(options.weights, dtype=float)
    fields = {name: getattr(result, name).copy() for name in ("q", "error", "iterations", "converged", "within_limits")}
    status, violations = list(result.status), list(result.violations)
    for r in rows:
        q, held = result.q[r].copy(), np.zeros(task.n_joints, dtype=bool)
        used = int(result.iterations[r])
        for _ in range(ROUNDS):
            beyond = (q < limits[:, 0]) | (q > limits[:, 1])
            if not beyond.any():
                break
            held |= beyond
            q = np.clip(q, limits[:, 0], limits[:, 1])
            again = solve_ik(task, targets[r][None], q[None], replace(         # no secondary task: it would move
                options, method="weighted", weights=tuple(np.where(held, HELD, base)), secondary=None))  # held joints
            used += int(again.iterations[0])
            if not again.converged[0]:
                break
            q = again.q[0]
            if again.status[0] == CONVERGED:
                fields["q"][r], fields["error"][r] = again.q[0], again.error[0]
                fields["converged"][r], fields["within_limits"][r] = True, True
                status[r], violations[r] = CONVERGED, ()
                break
        fields["iterations"][r] = used
    if status == list(result.status):
        return replace(result, iterations=fields["iterations"])
    solved = sum(a != b for a, b in zip(status, result.status))
    limited = [w for w in row_warnings(fields["converged"], fields["within_limits"], options) if w.endswith(LIMITED)]
    warnings = [w for w in result.warnings if not w.endswith(LIMITED)] + limited
    warnings.append(f"{solved} row(s) reached within the joint limits by holding the joints that passed a limit at "
                    "it (the task is redundant)")
    return replace(result, **fields, status=tuple(status), violations=tuple(violations), warnings=tuple(warnings))
