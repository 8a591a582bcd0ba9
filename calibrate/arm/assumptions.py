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

from .model import Parameters, SessionModel, cost_of, normal_equations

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

    def __init__(self, model: SessionModel, residual: np.ndarray, mask: np.ndarray):
        self.model, self.residual, self.mask = model, residual, mask
        n, M, G = len(model.rows), model.M, model.G
        groups = model.frames.n_groups
        self.off = {"a": np.zeros((groups, n)), "ac": np.zeros((groups, n, G)), "u": np.zeros((groups, n))}
        self.sh = {"count": np.zeros((groups, M)), "ac": np.zeros((groups, M, 3, G)), "d": np.zeros((groups, M, 3, 3)),
                   "u": np.zeros((groups, M, 3))}

    def add(self, frames, c, b_c, d_c, gt) -> None:
        model, off, sh = self.model, self.off, self.sh
        n, M, K = len(model.rows), model.M, model.K
        predicted, poses, chain = c.predicted, c.poses, c.chain
        w = self.mask[frames]
        scale = np.where(d_c > 1e-300, 1.0 / np.where(d_c > 1e-300, d_c, 1.0), 0.0)
        dense = c.dense                                      # masked by normal_equations
        rotations = c.rotations * w[..., None, None]
        jt = c.angle * w[..., None]
        e = self.residual[frames] * w[..., None]
        g_of = model.frames.groups[frames]
        # shifts: a marker's three columns are its link's rotation on its own rows
        rt_dense = np.einsum("bmji,kbmj->bmik", rotations, dense, optimize=True)      # (B, M, 3, K)
        coupling = np.einsum("bmji,bmj->bmi", rotations, jt)                          # (B, M, 3)
        gradient = np.einsum("bmji,bmj->bmi", rotations, e)                           # (B, M, 3)
        for group in np.unique(g_of):
            inside = g_of == group
            sh["count"][group] += w[inside].sum(axis=0)
            sh["ac"][group, :, :, :K] += rt_dense[inside].sum(axis=0)
            for m in range(M):
                sh["ac"][group, m, :, K + 3 * m:K + 3 * m + 3] += w[inside, m].sum() * np.eye(3)
            weighted = coupling[inside] * scale[inside, None, None]                    # (b, M, 3)
            sh["d"][group] += np.einsum("bmi,bmj->mij", weighted, coupling[inside])
            sh["ac"][group] -= np.einsum("bmi,bg->mig", weighted, b_c[inside])
            sh["u"][group] += gradient[inside].sum(axis=0) - (weighted * gt[inside, None, None]).sum(axis=0)
        # offsets: a joint's column during a group
        for joint in range(n):
            column = model.joint_column(poses, chain, joint, predicted) * w[..., None]    # (B, M, 3)
            if not column.any():
                continue
            flat_ac = np.concatenate([np.einsum("bmc,kbmc->bk", column, dense, optimize=True),
                                      np.einsum("bmc,bmcj->bmj", column, rotations).reshape(len(column), 3 * M)], axis=1)
            a = (column ** 2).sum(axis=(1, 2))
            u = (column * e).sum(axis=(1, 2))
            coupling_k = (column * jt).sum(axis=(1, 2))
            for group in np.unique(g_of):
                inside = g_of == group
                weighted = coupling_k[inside] * scale[inside]
                off["a"][group, joint] += a[inside].sum() - (weighted * coupling_k[inside]).sum()
                off["ac"][group, joint] += flat_ac[inside].sum(axis=0) - weighted @ b_c[inside]
                off["u"][group, joint] += u[inside].sum() - (weighted * gt[inside]).sum()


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
        sums = _Sums(model, residual, mask)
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
