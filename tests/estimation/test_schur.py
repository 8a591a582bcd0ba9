"""The Schur-complement solver's fast paths against the plain linear algebra they replace."""

from __future__ import annotations

import numpy as np

from calibrate.estimation.schur import (
    RCOND,
    ArrowBlocks,
    FrameBlocks,
    covariance_blocks,
    damped_step,
    normal_blocks,
    psd_pinv,
)


def _gram(rng, frames, size, rows):
    j = rng.normal(size=(frames, rows, size))
    return np.matmul(j.transpose(0, 2, 1), j)


def test_psd_pinv_equals_pinv_with_empty_rows():
    rng = np.random.default_rng(1)
    m = _gram(rng, 50, 5, 8)
    m[3, 1, :] = m[3, :, 1] = 0.0            # a parameter no row touches (pinned, or unobserved)
    m[7, [0, 4], :] = m[7, :, [0, 4]] = 0.0
    expected = np.linalg.pinv(m, rcond=RCOND, hermitian=True)
    got = psd_pinv(m)
    assert np.allclose(got, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())
    assert np.all(got[3, 1] == 0) and np.all(got[7][:, [0, 4]] == 0)


def test_psd_pinv_falls_back_where_a_direction_is_below_the_cut_off():
    rng = np.random.default_rng(2)
    m = _gram(rng, 20, 4, 6)
    q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    m[5] = q @ np.diag([1.0, 0.5, 0.2, 1e-13]) @ q.T   # not axis-aligned: only pinv drops it
    expected = np.linalg.pinv(m, rcond=RCOND, hermitian=True)
    got = psd_pinv(m)
    assert np.abs(got[5]).max() < 100                 # the plain inverse would be ~1e13
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def _arrow_system(rng, frames=40, groups=3, shared=6, own=4, globals_per_group=5):
    """Jacobians with the hand's structure: group g's rows touch the shared block, its own block and its globals."""
    L, G = shared + own * groups, globals_per_group * groups
    jl, jg = [], []
    for g in range(groups):
        rows = 7
        block_l, block_g = np.zeros((frames, rows, L)), np.zeros((frames, rows, G))
        block_l[..., :shared] = rng.normal(size=(frames, rows, shared))
        block_l[..., shared + own * g:shared + own * (g + 1)] = rng.normal(size=(frames, rows, own))
        block_g[..., globals_per_group * g:globals_per_group * (g + 1)] = rng.normal(size=(frames, rows, globals_per_group))
        jl.append(block_l)
        jg.append(block_g)
    shared_rows = np.zeros((frames, 9, L))
    shared_rows[..., :shared] = rng.normal(size=(frames, 9, shared))
    jl = np.concatenate(jl + [shared_rows], axis=1)
    jg = np.concatenate(jg + [np.zeros((frames, 9, G))], axis=1)
    jl[0, :, shared:shared + 2] = 0.0           # a pinned frame's angles
    jl[5, :, shared + own + 3] = 0.0            # an unobserved angle
    residual = rng.normal(size=jl.shape[:2])
    a, b, d, gg, gl = normal_blocks(jg, jl, residual)
    parts = [(slice(shared + own * g, shared + own * (g + 1)), np.arange(globals_per_group * g, globals_per_group * (g + 1)))
             for g in range(groups)]
    arrow = ArrowBlocks(a, np.ascontiguousarray(b[:, :, :shared].transpose(0, 2, 1)),
                        [(local, glob, b[:, glob][:, :, local]) for local, glob in parts], d, gg, gl)
    return (a, b, d, gg, gl), arrow


def test_arrow_blocks_step_equals_the_dense_step():
    rng = np.random.default_rng(3)
    blocks, arrow = _arrow_system(rng)
    assert np.array_equal(arrow.b, blocks[1])
    for damping in (1e-6, 1e-2, 10.0):
        dg, dl = arrow.step(damping)
        dense_g, dense_l = FrameBlocks(*blocks).step(damping)
        assert np.allclose(dg, dense_g, rtol=1e-9, atol=1e-12 * np.abs(dense_g).max())
        assert np.allclose(dl, dense_l, rtol=1e-9, atol=1e-12 * np.abs(dense_l).max())
        assert np.all(dl[0, 6:8] == 0) and dl[5, 6 + 4 + 3] == 0


def test_damped_step_and_covariance_match_explicit_elimination():
    rng = np.random.default_rng(4)
    (a, b, d, gg, gl), _ = _arrow_system(rng, frames=10)
    dg, dl = damped_step(a, b, d, gg, gl, 0.0)
    d_inv = np.linalg.pinv(d, rcond=RCOND, hermitian=True)
    schur = a - np.einsum("fgl,flm,fhm->gh", b, d_inv, b)
    rhs = gg - np.einsum("fgl,flm,fm->g", b, d_inv, gl)
    expected = np.linalg.solve(schur, rhs)
    assert np.allclose(dg, expected, rtol=1e-8)
    assert np.allclose(dl, np.einsum("flm,fm->fl", d_inv, gl - np.einsum("fgl,g->fl", b, expected)), rtol=1e-8, atol=1e-12)
    inverse, per_frame = covariance_blocks(a, b, d)
    assert np.allclose(inverse, np.linalg.inv(schur), rtol=1e-8)
    assert per_frame.shape == gl.shape and np.all(per_frame[0, 6:8] == 0)
