"""The block LDL^T kernels (_kernels/blockldl.py) against the dense NumPy reference
(activesusp.testing.reference_ldl): the same factors, the same solution, the pivot check."""

from __future__ import annotations

import numpy as np
import pytest

from activesusp._kernels import blockldl as BL
from activesusp.solve import BlockSymbolic, particle_ordering
from activesusp.testing.reference_ldl import block_ldl, block_solve, dense_matrix


def random_system(n, n_pairs, seed, spd=True):
    """A resistance-like system: positive drag-like one-body blocks and random PSD pair blocks
    (B = G G^T, 6 x 6) on random distinct pairs."""
    rng = np.random.default_rng(seed)
    keys = rng.choice(n * (n - 1) // 2, size=n_pairs, replace=False)
    iu = np.triu_indices(n, 1)
    pi, pj = iu[0][keys].astype(np.int64), iu[1][keys].astype(np.int64)
    order = np.lexsort((pj, pi))
    pi, pj = pi[order], pj[order]
    a = rng.uniform(0.5, 2.0, n)
    diag = np.zeros((n, 3, 3))
    diag[:, 0, 0] = diag[:, 1, 1] = a
    diag[:, 2, 2] = 4.0 / 3.0 * a ** 3
    G = rng.normal(size=(n_pairs, 6, 6)) * rng.uniform(0.1, 30.0, (n_pairs, 1, 1))
    blocks = G @ G.transpose(0, 2, 1)
    if not spd:
        diag[n // 2] = -1e6 * np.eye(3)  # far beyond what the pair blocks can lift
    return diag, blocks, pi, pj


@pytest.mark.parametrize("n,n_pairs,seed", [(6, 8, 0), (25, 60, 1), (40, 100, 2)])
def test_factors_equal_the_dense_reference(n, n_pairs, seed):
    diag, blocks, pi, pj = random_system(n, n_pairs, seed)
    perm = particle_ordering(n, pi, pj)
    sym = BlockSymbolic(n, pi, pj)
    assert np.array_equal(np.sort(sym.perm), np.arange(n))
    assert sym.factor(diag, blocks) == -1
    L, D = block_ldl(dense_matrix(diag, blocks, pi, pj), perm)
    np.testing.assert_allclose(np.linalg.inv(sym.Dinv), D, rtol=1e-9, atol=1e-9 * np.abs(D).max())
    # every stored block of L equals the reference; every block not stored is zero there
    stored = np.zeros((n, n), dtype=bool)
    for c in range(n):
        for s in range(sym.Lp[c], sym.Lp[c + 1]):
            r = sym.Li[s]
            assert r > c
            stored[r, c] = True
            np.testing.assert_allclose(sym.Lx[s], L[r, c], rtol=1e-8, atol=1e-10)
    lower = np.tril(np.ones((n, n), dtype=bool), -1)
    assert np.abs(L[lower & ~stored]).max(initial=0.0) == 0.0


@pytest.mark.parametrize("seed", [3, 4])
def test_solution_equals_dense_solve(seed):
    n = 30
    diag, blocks, pi, pj = random_system(n, 70, seed)
    b = np.random.default_rng(seed).normal(size=3 * n)
    sym = BlockSymbolic(n, pi, pj)
    assert sym.factor(diag, blocks) == -1
    x = sym.solve(b)
    A = dense_matrix(diag, blocks, pi, pj)
    x_ref = np.linalg.solve(A, b)
    np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-12 * np.abs(x_ref).max())
    L, D = block_ldl(A, sym.perm)
    np.testing.assert_allclose(block_solve(L, D, sym.perm, b), x_ref, rtol=1e-9, atol=1e-12 * np.abs(x_ref).max())
    y = np.empty(3 * n)
    BL.block_matvec(diag, blocks, pi, pj, x, y)  # the residual check's operator
    np.testing.assert_allclose(y, A @ x, rtol=1e-12, atol=1e-12 * np.abs(b).max())


def test_refactor_on_the_same_pattern_is_exact():
    """A second numeric factorization on the same symbolic analysis (work arrays reused) gives
    the factors of the new values, bit for bit as a fresh analysis."""
    n = 30
    diag, blocks, pi, pj = random_system(n, 70, 5)
    sym = BlockSymbolic(n, pi, pj)
    sym.factor(diag * 3.0, blocks * 0.5)
    sym.factor(diag, blocks)
    fresh = BlockSymbolic(n, pi, pj)
    fresh.factor(diag, blocks)
    assert np.array_equal(sym.Lx, fresh.Lx) and np.array_equal(sym.Dinv, fresh.Dinv)


def test_not_positive_definite_is_reported():
    n = 20
    diag, blocks, pi, pj = random_system(n, 30, 6, spd=False)
    sym = BlockSymbolic(n, pi, pj)
    k = sym.factor(diag, blocks)
    assert k >= 0
    assert np.all(sym.y == 0.0)  # the work array is left reusable
    # the reference agrees that A is not SPD
    assert np.linalg.eigvalsh(dense_matrix(diag, blocks, pi, pj)).min() < 0


def test_inverse_of_spd3():
    rng = np.random.default_rng(7)
    for _ in range(20):
        G = rng.normal(size=(3, 3))
        M = G @ G.T + 0.1 * np.eye(3)
        out = np.empty((3, 3))
        assert BL._inv_spd3(M, out) > 0
        np.testing.assert_allclose(out @ M, np.eye(3), atol=1e-9)
    assert not BL._inv_spd3(-np.eye(3), np.empty((3, 3))) > 0
    assert not BL._inv_spd3(np.diag([1.0, -1.0, 1.0]), np.empty((3, 3))) > 0
    assert not BL._inv_spd3(np.full((3, 3), np.nan), np.empty((3, 3))) > 0


def _perturbed(diag, blocks, seed, size):
    """The same pattern with every pair block changed by a relative O(size) PSD amount (as the
    closest lubrication pairs change over one step)."""
    rng = np.random.default_rng(seed)
    G = rng.normal(size=blocks.shape) * size
    return diag.copy(), blocks + np.einsum("pij,pkj->pik", G, G) * np.abs(blocks).max(axis=(1, 2))[:, None, None]


@pytest.mark.parametrize("seed", [5, 6])
def test_pcg_with_a_stale_factor_equals_the_numpy_recurrence_and_the_dense_solve(seed):
    """block_pcg against solve._pcg (the same recurrence in NumPy, the same x0 = M^-1 b and
    preconditioner): the same iteration count, the same iterate; and the true solution."""
    from activesusp.solve import _pcg

    n = 40
    diag, blocks, pi, pj = random_system(n, 100, seed)
    sym = BlockSymbolic(n, pi, pj)
    assert sym.factor(diag, blocks) == -1  # the "start of the step"
    diag2, blocks2 = _perturbed(diag, blocks, seed, 0.3)
    sym.assemble(diag2, blocks2)  # the predictor's matrix; the factor stays the start's
    b = np.random.default_rng(seed).normal(size=3 * n)
    x, it = sym.pcg(b, 1e-12, 200)
    A = dense_matrix(diag2, blocks2, pi, pj)
    assert it > 1  # the stale factor is not the inverse
    x_ref, it_ref, ok = _pcg(A, b, sym.solve(b), sym.solve, 1e-12, 200, None, "blockldl")
    assert ok and it == it_ref
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-10 * np.abs(x_ref).max())
    np.testing.assert_allclose(A @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=0, atol=1e-8 * np.abs(x_ref).max())


def test_pcg_reports_too_few_iterations_and_an_indefinite_matrix():
    n = 30
    diag, blocks, pi, pj = random_system(n, 70, 7)
    sym = BlockSymbolic(n, pi, pj)
    sym.factor(diag, blocks)
    d2, b2 = _perturbed(diag, blocks, 7, 0.5)
    sym.assemble(d2, b2)
    b = np.random.default_rng(7).normal(size=3 * n)
    assert sym.pcg(b, 1e-12, 1)[1] == -1
    bad, _, _, _ = random_system(n, 70, 7, spd=False)
    sym.assemble(bad, blocks)
    assert sym.pcg(b, 1e-12, 50)[1] == -2


def test_reuse_pays_only_where_the_factorization_is_dear():
    """reuse_iterations: 0 on a chain (no fill: the factorization costs about an iteration), a
    positive number of iterations on a dense pattern (all pairs of 60 particles: the
    factorization is ~N times an iteration)."""
    n = 200
    pi = np.arange(n - 1, dtype=np.int64)
    chain = BlockSymbolic(n, pi, pi + 1)
    assert chain.reuse_iterations == 0
    m = 60
    iu = np.triu_indices(m, 1)
    dense = BlockSymbolic(m, iu[0].astype(np.int64), iu[1].astype(np.int64))
    assert dense.reuse_iterations >= 3
