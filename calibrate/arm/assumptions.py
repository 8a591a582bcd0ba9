"""Testing the session model's assumptions from the data: a shared home, markers fixed on their links.

The refinement assumes that every sweep's other joints sit at their home readings and that a
marker sits at one point of its link in every sweep. Either can fail in a real cell (a joint
0.2 deg off home during another joint's sweep; a marker knocked between two sweeps) and bias
every parameter while the free per-frame angles hide it. Each possible violation is an extra
parameter that is zero under the assumption:

- an offset of joint k during group g (k not the joint g sweeps): one parameter,
- a shift of marker m from group g on (it was knocked before group g and stayed there): three
  parameters, in its link frame.

At the refinement's solution the score test (Rao) asks, for each one alone, whether freeing it
would lower the cost by more than noise explains: with ``u`` the gradient of the log-likelihood
in the extra's direction and ``I`` its information given every current parameter (the frame
angles eliminated), ``u' I^-1 u / sigma^2`` is chi-square with 1 or 3 degrees of freedom under
the assumption. The single most significant extra beyond a false-alarm chance of 1e-6 whose
estimated size also matters (:data:`MIN_OFFSET`, :data:`MIN_SHIFT`) is flagged; the refinement
frees it and tests again, so one real fault does not make every other candidate look significant.

Every sum the test needs is accumulated per group (and per marker) in one pass over the frames.
"""

from __future__ import annotations

import numpy as np

from .model import Parameters, SessionModel
from .moments import MomentBlock
from .normal import dense_dot, normal_equations
from .residual import cost_of

#: chi-square quantiles 1 - 1e-6 with 1 and 3 degrees of freedom
CHI2_1, CHI2_3 = 23.93, 30.66
#: an offset or a shift smaller than this is not worth a parameter, whatever its significance (rad or m; m)
MIN_OFFSET, MIN_SHIFT = 1e-4, 2e-4
#: samples of a marker in a group below which it tells nothing about that group
MIN_SAMPLES = 10


class _Sums:
    """Per group: each joint's offset column and each marker's shift columns, reduced against the model.

    Filled block by block (:meth:`add`, called by :func:`normal_equations` as it assembles the
    system, so no second pass over the frames): dicts of arrays indexed [group, joint] (offsets,
    scalars and (G,) rows) and [group, marker] (shifts, 3-vectors, 3 x 3 and 3 x G blocks), each
    already net of the per-frame angles.
    """

    def __init__(self, model: SessionModel, mask: np.ndarray):
        self.model, self.mask = model, mask
        n, M, G = len(model.rows), model.M, model.G
        groups = model.frames.n_groups
        self.off = {"a": np.zeros((groups, n)), "ac": np.zeros((groups, n, G)), "u": np.zeros((groups, n))}
        self.sh = {"count": np.zeros((groups, M)), "ac": np.zeros((groups, M, 3, G)), "d": np.zeros((groups, M, 3, 3)),
                   "u": np.zeros((groups, M, 3))}

    def add(self, block) -> None:
        """Add one block of :func:`normal_equations`' assembly (a :class:`~calibrate.arm.normal.Block` or a
        :class:`~calibrate.arm.moments.MomentBlock`)."""
        if isinstance(block, MomentBlock):
            self._add_moments(block)
            return
        model, off, sh = self.model, self.off, self.sh
        n, M, K, G = len(model.rows), model.M, model.K, model.G
        c, b_c, gt = block.columns, block.b, block.gt
        w = self.mask[block.frames]
        size = len(w)
        scale = np.where(block.d > 1e-300, 1.0 / np.where(block.d > 1e-300, block.d, 1.0), 0.0)
        g_of = model.frames.groups[block.frames]
        # shifts: a marker's three columns are its link's rotation on its own rows
        coupling = b_c[:, K:].reshape(size, M, 3)                                      # R^T (angle column)
        weighted = coupling * scale[:, None, None]                                     # (B, M, 3)
        counts = w.sum(axis=0) if len(block.runs) == 1 else None
        for (first, last), marker_dense in zip(block.runs, block.marker_dense):
            group, inside = g_of[first], slice(first, last)
            count = counts if counts is not None else w[inside].sum(axis=0)
            sh["count"][group] += count
            sh["ac"][group, :, :, :K] += marker_dense.transpose(0, 2, 1)
            for m in range(M):
                sh["ac"][group, m, :, K + 3 * m:K + 3 * m + 3] += count[m] * np.eye(3)
            sh["d"][group] += np.einsum("bmi,bmj->mij", weighted[inside], coupling[inside])
            sh["ac"][group] -= (weighted[inside].reshape(last - first, 3 * M).T @ b_c[inside]).reshape(M, 3, G)
            sh["u"][group] += block.gradient[inside].sum(axis=0) - (weighted[inside] * gt[inside, None, None]).sum(axis=0)
        # offsets: a joint's column during a group, every joint at once
        columns = model.joint_columns(c)                                               # (n, M, B, 3)
        if not w.all():
            columns *= w.T[None, :, :, None]
        a = np.square(columns).sum(axis=1).sum(axis=-1)                                # (n, B)
        u = dense_dot(columns, block.residual).T
        coupling_k = dense_dot(columns, block.angle).T
        by_marker = columns.transpose(1, 0, 2, 3)                                      # (M, n, B, 3), a view
        dense = c.dense.transpose(1, 0, 2, 3)                                          # (M, K, B, 3)
        for (first, last) in block.runs:
            group, inside = g_of[first], slice(first, last)
            rows = by_marker[:, :, inside].reshape(M, n, 3 * (last - first))
            with_dense = np.matmul(dense[:, :, inside].reshape(M, K, -1), rows.transpose(0, 2, 1)).sum(axis=0)  # (K, n)
            with_markers = np.matmul(rows, block.marker_rows[:, 3 * first:3 * last])                         # (M, n, 3)
            weighted_k = coupling_k[:, inside] * scale[inside]                                                # (n, b)
            off["a"][group] += a[:, inside].sum(axis=1) - (weighted_k * coupling_k[:, inside]).sum(axis=1)
            off["ac"][group, :, :K] += with_dense.T
            off["ac"][group, :, K:] += with_markers.transpose(1, 0, 2).reshape(n, 3 * M)
            off["ac"][group] -= weighted_k @ b_c[inside]
            off["u"][group] += u[:, inside].sum(axis=1) - (weighted_k * gt[inside]).sum(axis=1)


    def _add_moments(self, block: MomentBlock) -> None:
        """:meth:`add` of a piece of a sweep (one group): the same sums from its moments' products."""
        model, off, sh = self.model, self.off, self.sh
        M, K, G = model.M, model.K, model.G
        group = block.group
        own, joints = slice(K, K + 3), block.joints
        own_rows, joint_rows, everything = slice(K, G), slice(G, None), slice(0, G)
        # shifts
        sh["count"][group] += block.counts
        sh["ac"][group, :, :, :K] += block.gram[:, own, :K]
        for m in range(M):
            sh["ac"][group, m, :, K + 3 * m:K + 3 * m + 3] += block.counts[m] * np.eye(3)
        among = block.eliminated(own_rows, own_rows).reshape(M, 3, M, 3)
        sh["d"][group] += among[np.arange(M), :, np.arange(M), :]
        sh["ac"][group] -= block.eliminated(own_rows, everything).reshape(M, 3, G)
        sh["u"][group] += block.grad[:, own] - block.eliminated_gt(own_rows).reshape(M, 3)
        # offsets
        gram = block.gram[:, joints, joints]                                           # (M, n, n)
        off["a"][group] += np.einsum("mkk->k", gram) - np.diag(block.eliminated(joint_rows, joint_rows))
        off["ac"][group, :, :K] += block.gram[:, joints, :K].sum(axis=0)
        off["ac"][group, :, K:] += block.gram[:, joints, own].transpose(1, 0, 2).reshape(-1, 3 * M)
        off["ac"][group] -= block.eliminated(joint_rows, everything)
        off["u"][group] += block.grad[:, joints].sum(axis=0) - block.eliminated_gt(joint_rows)


def test_extras(model: SessionModel, p: Parameters, residual: np.ndarray, mask: np.ndarray, system=None, *,
                block_frames: int = 4096) -> list[dict]:
    """The extra the data demand most at the refinement's solution ``p``, if any (see the module docstring).

    ``system`` is the refinement's last linearisation: when it carries the sums of the test
    (``system.sums``, gathered as it was assembled, over the same samples) the test is made on it,
    at the linearised optimum; otherwise the system and the sums are assembled here at ``p``.

    Returns a list with at most one dict: ``kind`` ("offset" or "shift"), ``key`` ((group, joint)
    for an offset; (marker, first group) for a shift), ``group``, ``statistic``, ``dof``,
    ``estimate`` (rad or m; (3,) m for a shift) and ``std``.
    """
    fs = model.frames
    sums = getattr(system, "sums", None)
    if sums is None or sums.model is not model or sums.mask is not mask:
        sums = _Sums(model, mask)
        system = normal_equations(model, p, residual, mask, block_frames, visit=sums.add)
    n_samples = int(mask.sum())
    dof = max(3 * n_samples - model.G - int(system.free.sum()), 1)
    sigma2 = cost_of(residual, mask, block_frames) / dof
    if not sigma2 > 0:
        return []
    off, sh = sums.off, sums.sh
    groups = fs.n_groups
    candidates = []           # (kind, key, S_ee, S_ec (d, G), u (d,))
    for group in range(groups):
        moving = fs.group_moving(group)
        for joint in range(len(model.rows)):
            if joint == moving or (group, joint) in model.extras.offsets or not off["a"][group, joint] > 0:
                continue
            candidates.append(("offset", (group, joint), off["a"][group, joint][None, None],
                               off["ac"][group, joint][None], off["u"][group, joint][None]))
    for m in range(model.M):
        for first in range(1, groups):
            key = (m, first)
            if key in model.extras.shifts or sh["count"][first:, m].sum() < MIN_SAMPLES \
                    or sh["count"][:first, m].sum() < MIN_SAMPLES:
                continue
            count = sh["count"][first:, m].sum()
            s_ee = count * np.eye(3) - sh["d"][first:, m].sum(axis=0)
            candidates.append(("shift", key, s_ee, sh["ac"][first:, m].sum(axis=0), sh["u"][first:, m].sum(axis=0)))
    if not candidates:
        return []
    stacked = np.concatenate([c[3] for c in candidates], axis=0)              # (E, G)
    try:
        x = np.linalg.solve(system.schur, stacked.T)                          # (G, E)
    except np.linalg.LinAlgError:
        return []
    best, column = None, 0
    for kind, key, s_ee, s_ec, u in candidates:
        size = len(u)
        xs = x[:, column:column + size]
        column += size
        info = s_ee - s_ec @ xs
        score = u - xs.T @ system.rhs
        try:
            estimate = np.linalg.solve(info, score)
            covariance = np.linalg.inv(info) * sigma2
        except np.linalg.LinAlgError:
            continue
        if np.any(np.diag(info) <= 1e-12 * np.maximum(np.diag(s_ee), 1e-300)):
            continue
        statistic = float(score @ estimate) / sigma2
        limit, floor = (CHI2_1, MIN_OFFSET) if kind == "offset" else (CHI2_3, MIN_SHIFT)
        if statistic <= limit or np.linalg.norm(estimate) <= floor:
            continue
        if best is None or statistic / limit > best["statistic"] / best["limit"]:
            group = key[0] if kind == "offset" else key[1]
            best = {"kind": kind, "key": key, "group": group, "statistic": statistic, "dof": size, "limit": limit,
                    "estimate": float(estimate[0]) if kind == "offset" else estimate,
                    "std": float(np.sqrt(covariance[0, 0])) if kind == "offset" else np.sqrt(np.diag(covariance))}
    return [] if best is None else [best]
