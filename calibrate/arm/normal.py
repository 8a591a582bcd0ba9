"""The session model's normal equations, assembled block by block of frames.

A sweep's blocks are assembled from the moments of their angles (:mod:`calibrate.arm.moments`);
every other block's Jacobian columns (:meth:`calibrate.arm.model.SessionModel.columns`) are reduced to
their share of the normal equations with its frames' angles eliminated (one unknown per frame, a
Schur complement), so only the reduced system (G x G) and each frame's coupling row are kept.
The blocks are independent: worker threads build them side by side
(:func:`calibrate.parallel.ordered_map`) and their shares are added in the blocks'
order, so the sums do not depend on the number of threads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..estimation.schur import ScalarFrames, eliminate
from ..parallel import ordered_map
from .model import Columns, Parameters, SessionModel
from .moments import MIN_RUN_FRAMES, Coefficients, coefficients, coupling_rows, frame_pieces, moment_block, threaded

#: above this size (bytes) the dense frames' coupling rows (frames x G) are not kept: each solver step recomputes
#: what it needs of them from the Jacobian, block by block (a pass over the frames instead of memory)
COUPLING_BYTES = 256 * 2 ** 20


@dataclass(frozen=True, eq=False)
class Block:
    """One block of frames of :func:`normal_equations`, as its ``visit`` callback sees it (masked products)."""

    frames: slice               #: the block's frames
    columns: Columns            #: its Jacobian; ``dense`` masked
    rotations: np.ndarray       #: (B, M, 3, 3) the markers' columns, masked
    marker_rows: np.ndarray     #: (M, 3B, 3) the same, marker first: rows (frame, coordinate) of a marker's block
    angle: np.ndarray           #: (B, M, 3) the frame angles' column, masked
    residual: np.ndarray        #: (B, M, 3) masked
    gradient: np.ndarray        #: (B, M, 3) per frame, each marker's rotation transposed times its residual
    b: np.ndarray               #: (B, G) the frames' coupling rows
    d: np.ndarray               #: (B,) their curvatures
    gt: np.ndarray              #: (B,) their gradients
    runs: tuple                 #: (first, last) of each run of frames of one group, block indices
    marker_dense: tuple         #: per run (M, K, 3): sum over its frames of a marker's dense columns times its rotation


def dense_dot(dense: np.ndarray, column: np.ndarray) -> np.ndarray:
    """Each frame's dense columns (K, M, B, 3) against one column (B, M, 3): (B, K), marker by marker.

    ``einsum("kmbc,mbc->bk")`` without its slow generic loop: one product per marker on
    contiguous (K, B, 3) blocks, summed, then the coordinates.
    """
    by_marker = np.ascontiguousarray(column.transpose(1, 0, 2))            # (M, B, 3)
    total = np.multiply(dense[:, 0], by_marker[0])
    buffer = np.empty_like(total)
    for m in range(1, dense.shape[1]):
        np.multiply(dense[:, m], by_marker[m], out=buffer)
        total += buffer
    return total.sum(axis=-1).T


def _link_segments(model: SessionModel):
    """((first marker, last marker + 1, dense columns not zero there), ...) by link, or None.

    A row's columns move only the markers beyond it (links >= row + 2), and the free parameters
    are in row order, so on the markers of one link the dense columns are zero beyond a prefix
    (base and the rows before the link; extras excepted). None when the markers are not in link
    order (the whole product then).
    """
    links = model.links
    if links.size == 0 or np.any(np.diff(links) < 0):
        return None
    rows = np.array([row for row, _ in model.free], dtype=int)
    out = []
    for link in sorted(set(links.tolist())):
        inside = np.flatnonzero(links == link)
        out.append((int(inside[0]), int(inside[-1]) + 1, 6 + int(np.count_nonzero(rows <= link - 2))))
    return tuple(out)


def _add_gram(a: np.ndarray, dense: np.ndarray, segments, k_rows: int) -> None:
    """``a[:K, :K] += flat @ flat.T`` for the dense columns (K, M, B, 3), skipping their zero blocks (:func:`_link_segments`)."""
    K = dense.shape[0]
    flat = dense.reshape(K, -1)
    if segments is None:
        a[:K, :K] += flat @ flat.T
        return
    by_marker = dense.reshape(K, dense.shape[1], -1)                  # (K, M, B*3), a view
    for first, last, columns in segments:
        part = by_marker[:columns, first:last].reshape(columns, -1)  # a view: a marker's rows are contiguous
        a[:columns, :columns] += part @ part.T
    if K > k_rows:                                                    # extras: every marker, against every column
        extras = flat[k_rows:] @ flat.T
        a[k_rows:K, :K] += extras
        a[:k_rows, k_rows:K] += extras[:, :k_rows].T


@dataclass(frozen=True, eq=False)
class _Share:
    """One block's share of the normal equations (its frames' own rows are written in place)."""

    dense: np.ndarray           #: (K, K) the dense columns' products
    markers: np.ndarray         #: (K, 3M) the dense columns against the markers' columns
    counts: np.ndarray          #: (M,) samples per marker
    gradient: np.ndarray        #: (G,)
    reduction: np.ndarray       #: (G, G) what eliminating the frames' angles takes from the system
    reduction_rhs: np.ndarray   #: (G,) and from the gradient
    block: Block


def _share(model: SessionModel, p: Parameters, residual: np.ndarray, mask: np.ndarray, frames: slice, segments,
           b_c: np.ndarray, d_c: np.ndarray, gt_c: np.ndarray) -> _Share:
    """The share of the frames ``frames``; their coupling rows, curvatures and gradients into ``b_c``, ``d_c``, ``gt_c``."""
    K, M = model.K, model.M
    c = model.columns(p, frames)
    block_mask = mask[frames]
    size = len(c.predicted)
    dense = c.dense                                   # (K, M, B, 3), masked in place
    if block_mask.all():                              # the common case: no copies to mask
        rotations, jt, e = np.ascontiguousarray(c.rotations), c.angle, residual[frames]
    else:
        dense[:, ~block_mask.T] = 0.0                 # only the missing samples are touched
        rotations = c.rotations * block_mask[..., None, None]
        jt = c.angle * block_mask[..., None]
        e = residual[frames] * block_mask[..., None]
    flat = dense.reshape(K, -1)
    products = np.zeros((K, K))
    _add_gram(products, dense, segments, 6 + len(model.free))               # BLAS: the hot spot
    marker_rows = np.ascontiguousarray(rotations.transpose(1, 0, 2, 3)).reshape(M, 3 * size, 3)
    by_marker = dense.transpose(1, 0, 2, 3).reshape(M, K, 3 * size)          # a view: (b, c) rows together
    g_block = model.frames.groups[frames]
    edges = np.flatnonzero(np.r_[True, g_block[1:] != g_block[:-1], True])
    runs = tuple(zip(edges[:-1].tolist(), edges[1:].tolist()))
    marker_dense = tuple(np.matmul(by_marker[:, :, 3 * first:3 * last], marker_rows[:, 3 * first:3 * last])
                         for first, last in runs)                             # (M, K, 3) each
    gradient = np.einsum("bmcj,bmc->bmj", rotations, e)
    gg = np.concatenate([flat @ e.transpose(1, 0, 2).ravel(), gradient.sum(axis=0).ravel()])
    b_c[:, :K] = dense_dot(dense, jt)
    b_c[:, K:] = np.einsum("bmcj,bmc->bmj", rotations, jt).reshape(size, 3 * M)
    d_c[:] = (jt * jt).sum(axis=(1, 2))
    gt_c[:] = (jt * e).sum(axis=(1, 2))
    taken, taken_rhs = eliminate(b_c, d_c, gt_c)
    block = Block(frames=frames, columns=c, rotations=rotations, marker_rows=marker_rows, angle=jt, residual=e,
                  gradient=gradient, b=b_c, d=d_c, gt=gt_c, runs=runs, marker_dense=marker_dense)
    return _Share(dense=products, markers=sum(marker_dense).transpose(1, 0, 2).reshape(K, 3 * M),
                  counts=block_mask.sum(axis=0), gradient=gg, reduction=taken, reduction_rhs=taken_rhs, block=block)


def _moment_share(model: SessionModel, p: Parameters, residual: np.ndarray, mask: np.ndarray, frames: slice,
                  co: Coefficients, d_c: np.ndarray, gt_c: np.ndarray) -> _Share:
    """:func:`_share` of a piece of a sweep run, from its moments (:mod:`calibrate.arm.moments`); its frames'
    curvatures and gradients into ``d_c``, ``gt_c`` (its coupling rows are not kept: :func:`coupling_rows`)."""
    K, M = model.K, model.M
    block = moment_block(model, p, residual, mask, frames, co)
    d_c[:], gt_c[:] = block.d, block.gt
    everything = slice(0, model.G)
    taken, taken_rhs = block.eliminated(everything, everything), block.eliminated_gt(everything)
    own = slice(K, K + 3)
    return _Share(dense=block.gram[:, :K, :K].sum(axis=0),
                  markers=block.gram[:, :K, own].transpose(1, 0, 2).reshape(K, 3 * M), counts=block.counts,
                  gradient=np.concatenate([block.grad[:, :K].sum(axis=0), block.grad[:, own].ravel()]),
                  reduction=taken, reduction_rhs=taken_rhs, block=block)


def normal_equations(model: SessionModel, p: Parameters, residual: np.ndarray, mask: np.ndarray,
                     block_frames: int = 4096, visit=None, coupling_bytes: int = COUPLING_BYTES,
                     min_run: int = MIN_RUN_FRAMES) -> ScalarFrames:
    """The normal equations of the session model over the ``mask`` samples, one angle per frame.

    Assembled block by block of frames (memory stays bounded). A sweep's frames (a run of at
    least ``min_run`` frames, :func:`~calibrate.arm.moments.sweep_runs`) come from the moments of
    their angles (:mod:`calibrate.arm.moments`). Every other block comes from its dense columns:
    those of base, rows and extras by BLAS, a marker's block of them against its three columns
    (its link's rotation on its own rows) by one product per marker (the dense layout puts a
    marker's rows together), and each marker's own block directly (R^T R = I: its sample count).
    Each block's frame angles are eliminated as it is assembled
    (:func:`~calibrate.estimation.schur.eliminate`, or a sweep's
    :meth:`~calibrate.arm.moments.MomentBlock.eliminated`), so only the reduced system (G x G),
    each frame's curvature and gradient and, for dense blocks that fit, their coupling rows are
    kept (the back-substitution's; see below). ``residual`` is observed minus
    predicted (F, M, 3); samples outside ``mask`` do not count, whatever it holds there.
    ``visit(block)``, when given, is called with every block in the frames' order, a
    :class:`Block` or a :class:`~calibrate.arm.moments.MomentBlock` (so a caller needing more
    sums makes no second pass). The system's coupling rows are an (F, G) array when every frame
    is a dense one and they take at most ``coupling_bytes``; otherwise a function ``dg -> b @ dg``
    for the back-substitution, which recomputes a sweep's rows from its coefficients (cheap) and a
    dense block's from its columns (:func:`coupling_times`) unless they fit in ``coupling_bytes``.
    """
    K, G, M = model.K, model.G, model.M
    F = model.frames.n_frames
    a = np.zeros((G, G))
    gg = np.zeros(G)
    pieces, runs = frame_pieces(model.frames, block_frames, min_run)
    fitted = coefficients(model, p, [first for first, _ in runs], with_joints=visit is not None)
    dense_frames = sum(frames.stop - frames.start for frames, run in pieces if run is None)
    keep = dense_frames * G * 8 <= coupling_bytes
    b = np.zeros((F, G)) if keep and not runs else None       # the rows in place; else the dense pieces' kept apart
    kept = {}
    d = np.zeros(F)
    gt = np.zeros(F)
    reduction = np.zeros((G, G))
    reduction_rhs = np.zeros(G)
    segments = _link_segments(model)

    def build(piece):
        frames, run = piece
        if run is not None:
            return _moment_share(model, p, residual, mask, frames, fitted[run], d[frames], gt[frames])
        rows = b[frames] if b is not None else np.zeros((frames.stop - frames.start, G))
        if b is None and keep:
            kept[frames.start] = rows
        return _share(model, p, residual, mask, frames, segments, rows, d[frames], gt[frames])

    for share in ordered_map(build, pieces, threads=threaded(pieces)):
        a[:K, :K] += share.dense
        a[:K, K:] += share.markers
        for m in range(M):
            a[K + 3 * m:K + 3 * m + 3, K + 3 * m:K + 3 * m + 3] += share.counts[m] * np.eye(3)
        gg += share.gradient
        reduction += share.reduction
        reduction_rhs += share.reduction_rhs
        if visit is not None:
            visit(share.block)
        del share                                # free this block's columns before more are built
    a[K:, :K] = a[:K, K:].T
    if b is None:
        def b(dg, model=model, p=p, mask=mask, block_frames=block_frames, pieces=pieces, fitted=fitted, kept=kept):
            out = np.zeros(F)
            again = [frames for frames, run in pieces if run is None and frames.start not in kept]
            if again:
                out += coupling_times(model, p, mask, dg, block_frames, pieces=again)
            for frames, run in pieces:
                if run is not None:
                    out[frames] = coupling_rows(model, p, mask, frames, fitted[run]) @ dg
                elif frames.start in kept:
                    out[frames] = kept[frames.start] @ dg
            return out
    return ScalarFrames.reduced(a - reduction, gg - reduction_rhs, b, d, gt)


def coupling_times(model: SessionModel, p: Parameters, mask: np.ndarray, dg: np.ndarray,
                   block_frames: int = 4096, pieces=None) -> np.ndarray:
    """``b @ dg`` (F,) for the coupling rows ``b`` of :func:`normal_equations` at ``p``, recomputed block by block.

    Each frame's row is its angle column against every global column, so ``b_f @ dg`` is the angle
    column against the Jacobian applied to ``dg``: one pass over the columns, no (F, G) array.
    ``pieces``: the slices of frames to compute (default all, by blocks of ``block_frames``); 0 elsewhere.
    """
    K, M = model.K, model.M
    F = model.frames.n_frames
    out = np.zeros(F)
    markers = dg[K:].reshape(M, 3)
    if pieces is None:
        pieces = [slice(start, min(start + block_frames, F)) for start in range(0, F, block_frames)]
    for frames in pieces:
        c = model.columns(p, frames)
        block_mask = mask[frames]
        moved = np.tensordot(dg[:K], c.dense, axes=1).transpose(1, 0, 2)              # (B, M, 3)
        moved += np.einsum("bmcj,mj->bmc", c.rotations, markers)
        out[frames] = ((c.angle * block_mask[..., None]) * moved).sum(axis=(1, 2))
        del c
    return out


