"""Differential tests: lubrication kernels vs the 3D NumPy oracle (reference_lubrication).

The oracle builds the full 12x12 two-sphere grand resistance from Jeffrey & Onishi's /
Jeffrey's lambda-form scalars and tensor forms and restricts it to (Ux, Uy, Omega_z); the
kernel uses direct in-plane formulas. Small sizes: also runs under NUMBA_DISABLE_JIT=1.
"""

import numpy as np
import pytest

from activesusp._kernels import blockldl as BL
from activesusp._kernels.contact import jo_dashpot_assembled, jo_dashpot_blocks
from activesusp._kernels.lubrication import (
    lubrication_assembled,
    lubrication_blocks,
    pair_radius_factors,
    lubrication_dissipation,
    lubrication_pair_forces,
    lubrication_stresslets,
)
from activesusp.testing.reference_lubrication import (
    IN_PLANE,
    grand_resistance_3d,
    reference_blocks,
    reference_dissipation,
    reference_pair_forces,
    reference_stresslets,
)

XI_MAX = 0.5


def scene(rng, n, radii_kind):
    """All pairs of n particles, gaps log-uniform in [1e-4, 0.5], some overlaps, some beyond."""
    if radii_kind == "mono":
        radius = np.ones(n)
    elif radii_kind == "bi":
        radius = np.where(rng.random(n) < 0.5, 1.0, 1.4)
    else:
        radius = rng.uniform(0.5, 1.5, n)
    pi, pj = np.triu_indices(n, 1)
    pi, pj = pi.astype(np.int64), pj.astype(np.int64)
    P = len(pi)
    xi = 10 ** rng.uniform(-4, np.log10(0.5), P)
    kind = rng.random(P)
    xi[kind < 0.15] = -rng.uniform(0, 0.05, (kind < 0.15).sum())  # overlaps
    xi[kind > 0.9] = rng.uniform(0.5, 0.8, (kind > 0.9).sum())   # beyond the cutoff
    s = radius[pi] + radius[pj]
    dist = (xi + 2) * s / 2
    ang = rng.uniform(0, 2 * np.pi, P)
    rij = np.column_stack([np.cos(ang), np.sin(ang)]) * dist[:, None]
    L = rng.normal(size=(2, 2))
    dvec = rng.normal(size=3 * n)
    return pi, pj, rij, dist, radius, L, dvec


CASES = [(seed, kind) for seed in range(3) for kind in ("mono", "bi", "poly")]


def close(x, y, rtol=1e-11):
    scale = max(np.abs(y).max(), 1e-300)
    assert np.abs(x - y).max() <= rtol * scale


@pytest.mark.parametrize("seed,kind", CASES)
def test_blocks_and_rhs_match_oracle(seed, kind):
    rng = np.random.default_rng(seed)
    pi, pj, rij, dist, radius, L, _ = scene(rng, 7, kind)
    delta = 10 ** rng.uniform(-4, -2)
    P, N = len(pi), len(radius)
    pre = rng.normal(size=(P, 6, 6))  # the kernel ADDs
    blocks, F, T = pre.copy(), np.ones((N, 2)), np.ones(N)
    n_active = lubrication_blocks(pi, pj, rij, dist, radius, delta, XI_MAX, L, blocks, F, T)
    rb, rF, rT, rn = reference_blocks(pi, pj, rij, dist, radius, delta, XI_MAX, L, N)
    assert n_active == rn
    close(blocks - pre, rb)
    close(F - 1.0, rF)
    close(T - 1.0, rT)


@pytest.mark.parametrize("seed,kind", CASES)
def test_blocks_added_in_place_are_the_assembled_blocks(seed, kind):
    """The compiled step adds the lubrication and contact-dashpot blocks straight into the
    permuted block matrix; that matrix is the one assemble_blocks makes of the (P, 6, 6) blocks
    (bit for bit), and its matvec (the residual check) is the dense A x."""
    from activesusp.solve import BlockSymbolic
    from activesusp.testing.reference_ldl import dense_matrix

    rng = np.random.default_rng(70 + seed)
    pi, pj, rij, dist, radius, L, dvec = scene(rng, 8, kind)
    keep = rng.random(len(pi)) < 0.6  # a sparse pattern, both orientations in the permuted matrix
    pi, pj, rij, dist = pi[keep], pj[keep], rij[keep], dist[keep]
    P, N = len(pi), len(radius)
    diag = np.zeros((N, 3, 3))
    diag[:, 0, 0] = diag[:, 1, 1] = radius
    diag[:, 2, 2] = 4.0 / 3.0 * radius ** 3
    sym = BlockSymbolic(N, pi, pj)
    assert set(sym.pflip) == {0, 1}
    for jo in (False, True):
        blocks, F0, T0 = np.zeros((P, 6, 6)), np.zeros((N, 2)), np.zeros(N)
        Fa, Ta = np.zeros((N, 2)), np.zeros(N)
        lubrication_blocks(pi, pj, rij, dist, radius, 1e-3, XI_MAX, L, blocks, F0, T0, jo)
        BL.start_assembly(diag, sym.perm, sym.Adiag, sym.Ax)
        lubrication_assembled(pi, pj, rij, dist, radius, pair_radius_factors(pi, pj, radius), 1e-3, XI_MAX, L,
                              sym.pinv, sym.pslot, sym.pflip, sym.Adiag, sym.Ax, Fa, Ta, jo)
        if jo:  # the study's contact model: the dashpot where lubrication skips the contacts
            jo_dashpot_blocks(pi, pj, rij, dist, radius, 40.0, 6.9, L, blocks, F0, T0)
            jo_dashpot_assembled(pi, pj, rij, dist, radius, 40.0, 6.9, L, sym.pinv, sym.pslot, sym.pflip,
                                 sym.Adiag, sym.Ax, Fa, Ta)
        Adiag, Ax = np.empty_like(sym.Adiag), np.empty_like(sym.Ax)
        BL.assemble_blocks(diag, blocks, pi, pj, sym.perm, sym.pinv, sym.Apair, sym.Aflip, Adiag, Ax)
        if jo:  # a pair in both sums in another order: round-off
            np.testing.assert_allclose(sym.Adiag, Adiag, rtol=1e-14, atol=1e-14 * np.abs(Adiag).max())
        else:
            np.testing.assert_array_equal(sym.Adiag, Adiag)
        np.testing.assert_array_equal(sym.Ax, Ax)
        np.testing.assert_array_equal(Fa, F0)
        np.testing.assert_array_equal(Ta, T0)
        y = np.empty(3 * N)
        BL.assembled_matvec(N, sym.perm, sym.Adiag, sym.Ap, sym.Ai, sym.Ax, dvec, y, sym.z, sym.w)
        A = dense_matrix(diag, blocks, pi, pj)
        close(y, A @ dvec, rtol=1e-13)


@pytest.mark.parametrize("seed,kind", CASES)
def test_pair_forces_stresslets_dissipation_match_oracle(seed, kind):
    rng = np.random.default_rng(100 + seed)
    pi, pj, rij, dist, radius, L, dvec = scene(rng, 7, kind)
    delta = 1e-3
    P = len(pi)
    f, t, S = np.full((P, 2), np.nan), np.full((P, 2), np.nan), np.full((P, 2, 2), np.nan)
    lubrication_pair_forces(pi, pj, rij, dist, radius, delta, XI_MAX, L, dvec, f, t)
    lubrication_stresslets(pi, pj, rij, dist, radius, delta, XI_MAX, L, dvec, S)
    rf, rt = reference_pair_forces(pi, pj, rij, dist, radius, delta, XI_MAX, L, dvec)
    close(f, rf)
    close(t, rt)
    close(S, reference_stresslets(pi, pj, rij, dist, radius, delta, XI_MAX, L, dvec))
    phi = lubrication_dissipation(pi, pj, rij, dist, radius, delta, XI_MAX, L, dvec)
    ref = reference_dissipation(pi, pj, rij, dist, radius, delta, XI_MAX, L, dvec)
    assert phi == pytest.approx(ref, rel=1e-11)
    assert phi >= 0


def test_sum_of_pair_forces_is_assembled_system():
    """sum_p pair forces on each particle == -A_lub @ Delta + (F, T) from lubrication_blocks."""
    rng = np.random.default_rng(7)
    pi, pj, rij, dist, radius, L, dvec = scene(rng, 6, "bi")
    N, P = len(radius), len(pi)
    blocks, F, T = np.zeros((P, 6, 6)), np.zeros((N, 2)), np.zeros(N)
    lubrication_blocks(pi, pj, rij, dist, radius, 1e-3, XI_MAX, L, blocks, F, T)
    A = np.zeros((3 * N, 3 * N))
    for p in range(P):
        idx = np.r_[3 * pi[p]:3 * pi[p] + 3, 3 * pj[p]:3 * pj[p] + 3]
        A[np.ix_(idx, idx)] += blocks[p]
    gen = -A @ dvec + np.column_stack([F, T]).ravel()
    f, t = np.zeros((P, 2)), np.zeros((P, 2))
    lubrication_pair_forces(pi, pj, rij, dist, radius, 1e-3, XI_MAX, L, dvec, f, t)
    acc = np.zeros((N, 3))
    np.add.at(acc[:, :2], pi, f)
    np.add.at(acc[:, :2], pj, -f)
    np.add.at(acc[:, 2], pi, t[:, 0])
    np.add.at(acc[:, 2], pj, t[:, 1])
    close(acc.ravel(), gen)


@pytest.mark.parametrize("lam", [0.5, 1.0, 1.4, 3.0])
def test_in_plane_restriction_is_exact(lam):
    """In the 3D oracle, (Ux, Uy, Wz) do not couple to (Uz, Wx, Wy) for in-plane n and E."""
    n = np.array([np.cos(0.7), np.sin(0.7), 0.0])
    R, rfe, rsu, rse = grand_resistance_3d(1.0, lam, n, 1e-2, 1e-3)
    out = np.setdiff1d(np.arange(12), IN_PLANE)
    assert np.abs(R[np.ix_(IN_PLANE, out)]).max() == 0.0
    assert np.allclose(R, R.T, rtol=0, atol=1e-14 * np.abs(R).max())
    E = np.zeros((3, 3))
    E[:2, :2] = [[0.3, 0.5], [0.5, -0.3]]
    assert np.abs(np.einsum("akl,kl->a", rfe, E)[out]).max() < 1e-14 * np.abs(rfe).max()
    s_dv = rsu[0] + rsu[1]  # stresslet from out-of-plane motion has no in-plane part,
    assert np.abs(s_dv[:2, :2][..., out]).max() < 1e-14 * np.abs(rsu).max()
    s_in = np.einsum("aijk->ijk", rsu)[..., IN_PLANE]  # and in-plane motion gives S_xz = S_yz = 0
    assert np.abs(s_in[:2, 2]).max() < 1e-14 * np.abs(rsu).max()
