"""Solvers of activesusp.solve against numpy.linalg.solve on random SPD systems."""

import sys

import numpy as np
import pytest

from activesusp.solve import (CGSolver, DiagonalSolver, DirectSolver, ResistanceSystem,
                              SolverError, auto_solver, available_backends)
from activesusp.testing.reference_assembly import dense_matrix


def spd_system(n=12, n_pairs=25, seed=0, scale=1.0):
    """Random SPD system: pair blocks M M^T (PSD), positive one-body drag."""
    rng = np.random.default_rng(seed)
    iu, ju = np.triu_indices(n, 1)
    sel = np.sort(rng.choice(len(iu), size=min(n_pairs, len(iu)), replace=False))
    m = rng.normal(size=(len(sel), 6, 6))
    blocks = scale * m @ m.transpose(0, 2, 1)
    diag = np.zeros((n, 3, 3))
    diag[:, [0, 1, 2], [0, 1, 2]] = rng.uniform(0.5, 2.0, size=(n, 3))
    return ResistanceSystem(n, diag, blocks, iu[sel].astype(np.int64),
                            ju[sel].astype(np.int64))


def dense(system):
    return dense_matrix(system.n, system.diag, system.blocks, system.pi, system.pj)


def backend_param(name):
    marks = [] if name == "superlu" else [pytest.mark.skipif(
        name not in available_backends(), reason=f"{name} not installed")]
    return pytest.param(name, marks=marks)


BACKENDS = [backend_param(b) for b in ("blockldl", "superlu", "qdldl", "cholespy")]


def rhs_for(system, seed=1):
    return np.random.default_rng(seed).normal(size=3 * system.n)


# ------------------------------------------------------------------ ResistanceSystem

def test_matrix_matches_oracle_and_pattern_is_reused():
    s = spd_system()
    A = s.matrix()
    np.testing.assert_allclose(A.toarray(), dense(s), atol=1e-12)
    pat = s.pattern()
    s.blocks = 2.0 * s.blocks  # new values, same pairs: pattern reused
    np.testing.assert_allclose(s.matrix().toarray(), dense(s), atol=1e-12)
    assert s.pattern() is pat
    s.pi, s.pj, s.blocks = s.pi[:-3], s.pj[:-3], s.blocks[:-3]
    s.pattern_version += 1  # new pair list: new pattern
    np.testing.assert_allclose(s.matrix().toarray(), dense(s), atol=1e-12)
    assert s.pattern() is not pat
    np.testing.assert_allclose(s.matrix(triangle=-1).toarray(), np.tril(dense(s)), atol=1e-12)


def test_changed_pairs_without_version_bump_is_refused():
    s = spd_system()
    s.matrix()
    s.pj = s.pj.copy()
    s.pj[0] = (s.pj[0] + 1) if s.pj[0] + 1 < s.n else s.pj[0] - 1
    with pytest.raises(ValueError, match="pattern_version"):
        s.matrix()


def test_single_particle_and_no_pairs():
    s = ResistanceSystem(1, np.diag([1.0, 1.0, 4 / 3])[None], None, None, None)
    assert not s.has_pairs and s.matrix().shape == (3, 3)
    x = DirectSolver("superlu").solve(s, np.array([1.0, 2.0, 4.0]))
    np.testing.assert_allclose(x, [1.0, 2.0, 3.0])


# ----------------------------------------------------------------------- direct solvers

@pytest.mark.parametrize("backend", BACKENDS)
def test_direct_matches_numpy_and_reuses_symbolic(backend):
    s = spd_system(seed=2)
    solver = DirectSolver(backend)
    b = rhs_for(s)
    np.testing.assert_allclose(solver.solve(s, b), np.linalg.solve(dense(s), b), rtol=1e-9,
                               atol=1e-12)
    assert not solver.info.reused_symbolic and solver.info.residual < 1e-12
    for k in range(3):  # values change, pattern does not
        s.blocks = s.blocks * (1.0 + 0.3 * k)
        s.diag = s.diag * 1.1
        np.testing.assert_allclose(solver.solve(s, b), np.linalg.solve(dense(s), b),
                                   rtol=1e-9, atol=1e-12)
        assert solver.info.reused_symbolic == (backend != "cholespy")
        assert solver.info.refactorized
    s.pi, s.pj, s.blocks = s.pi[5:], s.pj[5:], s.blocks[5:]
    s.pattern_version += 1
    x = solver.solve(s, b.reshape(-1, 3))  # (N, 3) in, (N, 3) out
    assert x.shape == (s.n, 3) and not solver.info.reused_symbolic
    np.testing.assert_allclose(x.ravel(), np.linalg.solve(dense(s), b), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_direct_result_does_not_depend_on_history(backend):
    """Resume reproducibility: a solver that factored earlier matrices of the same pattern
    returns bit for bit what a fresh solver returns."""
    s = spd_system(seed=21)
    b = rhs_for(s)
    used = DirectSolver(backend)
    for _ in range(3):
        s.blocks = s.blocks * 1.5
        used.solve(s, b)
    fresh = spd_system(seed=21)
    fresh.blocks = s.blocks.copy()
    np.testing.assert_array_equal(used.solve(s, b), DirectSolver(backend).solve(fresh, b))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("solver_cls", [DirectSolver, CGSolver])
def test_fresh_system_per_step_reuses_pattern(backend, solver_cls):
    """The simulation builds a new ResistanceSystem every step."""
    solver = (solver_cls(backend) if solver_cls is DirectSolver
              else solver_cls(backend, max_iter_before_refresh=0))  # refactor every step
    base = spd_system(seed=20)
    b = rhs_for(base)

    def fresh(version, sl=slice(None), scale=1.0):
        return ResistanceSystem(base.n, base.diag, scale * base.blocks[sl], base.pi[sl],
                                base.pj[sl], pattern_version=version)

    solver.solve(fresh(0), b)
    pat = solver._pattern_cache
    for k in range(3):
        s = fresh(0, scale=1.0 + k)
        np.testing.assert_allclose(solver.solve(s, b), np.linalg.solve(dense(s), b),
                                   rtol=1e-8, atol=1e-11)
        assert solver._pattern_cache is pat
        if solver.info.refactorized:
            assert solver.info.reused_symbolic == (backend != "cholespy")
    s = fresh(1, slice(0, -4))  # new pair list, new version
    np.testing.assert_allclose(solver.solve(s, b), np.linalg.solve(dense(s), b), rtol=1e-8,
                               atol=1e-11)
    assert solver._pattern_cache is not pat and not solver.info.reused_symbolic
    s = fresh(1, slice(4, None))  # same P, other pairs, version not bumped: rebuilt
    np.testing.assert_allclose(solver.solve(s, b), np.linalg.solve(dense(s), b), rtol=1e-8,
                               atol=1e-11)
    assert not solver.info.reused_symbolic


@pytest.mark.parametrize("backend", BACKENDS)
def test_non_spd_matrix_raises(backend):
    s = spd_system(seed=3)
    s.blocks = -s.blocks  # negative definite pair resistance
    with pytest.raises(SolverError, match="not symmetric positive definite") as exc:
        DirectSolver(backend).solve(s, rhs_for(s))
    assert f"N={s.n}" in str(exc.value) and "nnz=" in str(exc.value)


@pytest.mark.parametrize("backend", BACKENDS)
def test_singular_matrix_raises(backend):
    s = spd_system(n=6, n_pairs=4, seed=4)
    s.diag = s.diag.copy()
    s.diag[:, 2, 2] = 0.0  # no rotational drag
    s.blocks = np.zeros_like(s.blocks)  # and no pair resistance: singular
    with pytest.raises(SolverError, match="not symmetric positive definite"):
        DirectSolver(backend).solve(s, rhs_for(s))


@pytest.mark.parametrize("backend", BACKENDS)
def test_matrix_turning_indefinite_on_reused_pattern_raises(backend):
    s = spd_system(seed=5)
    solver = DirectSolver(backend)
    solver.solve(s, rhs_for(s))
    s.blocks = -3.0 * s.blocks  # qdldl's update path does not raise by itself
    with pytest.raises(SolverError, match="not symmetric positive definite"):
        solver.solve(s, rhs_for(s))
    s.blocks = -s.blocks / 3.0  # recovers on the next valid matrix
    solver.solve(s, rhs_for(s))
    assert solver.info.residual < 1e-12


@pytest.mark.parametrize("solver", [DirectSolver, CGSolver, DiagonalSolver])
def test_nan_rhs_raises_naming_the_particle(solver):
    s = spd_system(seed=6)
    if solver is DiagonalSolver:
        s.blocks = None
    b = rhs_for(s)
    b[7] = np.nan
    with pytest.raises(SolverError, match=r"non-finite.*particle 2, component y"):
        solver().solve(s, b)


def test_nan_in_matrix_raises():
    s = spd_system(seed=7)
    s.blocks = s.blocks.copy()
    s.blocks[3, 0, 0] = np.nan
    with pytest.raises(SolverError, match="non-finite entries"):
        DirectSolver().solve(s, rhs_for(s))


def test_residual_check_raises_with_diagnostics():
    s = spd_system(seed=8)
    with pytest.raises(SolverError, match=r"relative residual .* > check_tol") as exc:
        DirectSolver("superlu", check_tol=0.0).solve(s, rhs_for(s))
    assert "condition number" in str(exc.value)


def test_missing_optional_backend_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "qdldl", None)  # import qdldl -> ImportError
    with pytest.raises(ImportError, match=r"pip install qdldl; installed backends"):
        DirectSolver("qdldl")
    assert "qdldl" not in available_backends()
    with pytest.raises(ValueError, match="unknown backend"):
        DirectSolver("umfpack-or-so")


# --------------------------------------------------------------------------------- CG

def drifted(s, eps, seed):
    rng = np.random.default_rng(seed)
    s.blocks = s.blocks * (1.0 + eps * rng.uniform(-1, 1, size=(len(s.blocks), 1, 1)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_cg_matches_numpy(backend):
    s = spd_system(seed=9)
    cg = CGSolver(preconditioner=backend)
    b = rhs_for(s)
    np.testing.assert_allclose(cg.solve(s, b), np.linalg.solve(dense(s), b), rtol=1e-8,
                               atol=1e-11)
    assert cg.info.refactorized and cg.info.iterations <= 2  # exact preconditioner
    drifted(s, 0.05, 1)
    np.testing.assert_allclose(cg.solve(s, b), np.linalg.solve(dense(s), b), rtol=1e-8,
                               atol=1e-11)
    assert not cg.info.refactorized and cg.info.iterations > 1 and cg.info.residual < 1e-8


def test_cg_warm_start_needs_fewer_iterations():
    s = spd_system(seed=10)
    b = rhs_for(s)
    iters = {}
    for name in ("cold", "warm"):
        cg = CGSolver(max_iter_before_refresh=10**6)
        cg.solve(s, b)  # preconditioner = factor of this matrix
        s1 = spd_system(seed=10)
        s1.blocks = s.blocks.copy()
        drifted(s1, 0.2, 2)
        x_true = np.linalg.solve(dense(s1), b)
        x0 = (np.zeros_like(b) if name == "cold"
              else x_true + 1e-7 * np.random.default_rng(3).normal(size=b.size))
        np.testing.assert_allclose(cg.solve(s1, b, x0=x0), x_true, rtol=1e-8, atol=1e-11)
        iters[name] = cg.info.iterations
    assert iters["warm"] < iters["cold"]


def test_cg_refreshes_when_matrix_drifts():
    s = spd_system(seed=11)
    b = rhs_for(s)
    cg = CGSolver(max_iter_before_refresh=3)
    cg.solve(s, b)
    assert cg.info.refactorized and cg.n_refresh == 1
    cg.solve(s, b)  # same matrix: converged at once, no refresh due
    assert not cg.info.refactorized and cg.info.iterations <= 1
    cg.solve(s, b)
    assert cg.n_refresh == 1
    history = []
    for step in range(30):  # the matrix drifts away from the factored one
        drifted(s, 0.3, 100 + step)
        x = cg.solve(s, b)
        np.testing.assert_allclose(x, np.linalg.solve(dense(s), b), rtol=1e-8, atol=1e-11)
        history.append((cg.info.iterations, cg.info.refactorized))
        if cg.info.refactorized:
            break
    assert history[-1][1], f"the lagging preconditioner was never refreshed: {history}"
    assert history[-2][0] > 3  # triggered by the previous solve's iteration count
    assert all(it <= 3 for it, _ in history[:-2])  # and not earlier
    assert cg.n_refresh == 2 and history[-1][0] <= 1  # fresh factor: exact again


def test_cg_non_convergence_triggers_immediate_refresh():
    s = spd_system(seed=12)
    b = rhs_for(s)
    cg = CGSolver(maxiter=2, max_iter_before_refresh=10**6)
    cg.solve(s, b)
    drifted(s, 0.9, 4)  # far from the factored matrix: 2 iterations are not enough
    x = cg.solve(s, b)
    assert cg.info.refactorized and cg.n_refresh == 2
    np.testing.assert_allclose(x, np.linalg.solve(dense(s), b), rtol=1e-8, atol=1e-11)


def test_cg_keeps_factor_across_pattern_change():
    s = spd_system(seed=13)
    b = rhs_for(s)
    cg = CGSolver(max_iter_before_refresh=10**6)
    cg.solve(s, b)
    s.pi, s.pj, s.blocks = s.pi[:-2], s.pj[:-2], s.blocks[:-2]
    s.pattern_version += 1
    np.testing.assert_allclose(cg.solve(s, b), np.linalg.solve(dense(s), b), rtol=1e-8,
                               atol=1e-11)
    assert not cg.info.refactorized


# ------------------------------------------------------------------ diagonal and auto

def test_diagonal_solver():
    s = spd_system(seed=14)
    s.blocks = None
    b = rhs_for(s)
    x = DiagonalSolver().solve(s, b)
    np.testing.assert_allclose(x, b / np.diagonal(s.diag, axis1=1, axis2=2).ravel())
    assert DiagonalSolver().solve(s, b.reshape(-1, 3)).shape == (s.n, 3)


def test_diagonal_solver_refuses_non_diagonal_and_pairs():
    s = spd_system(seed=15)
    with pytest.raises(SolverError, match="pair resistance"):
        DiagonalSolver().solve(s, rhs_for(s))
    s.blocks = None
    s.diag = s.diag.copy()
    s.diag[4, 0, 2] = s.diag[4, 2, 0] = 0.1
    with pytest.raises(SolverError, match="particle 4 is not diagonal"):
        DiagonalSolver().solve(s, rhs_for(s))
    s.diag[4, 0, 2] = s.diag[4, 2, 0] = 0.0
    s.diag[5, 1, 1] = 0.0
    with pytest.raises(SolverError, match="particle 5"):
        DiagonalSolver().solve(s, rhs_for(s))


def test_auto_solver():
    assert isinstance(auto_solver(False, 10), DiagonalSolver)
    for n in (10, 10**4, 10**6):
        solver = auto_solver(True, n)
        assert isinstance(solver, DirectSolver) and solver.backend == available_backends()[0]


def test_qdldl_update_from_raw_arrays_equals_scipy_input():
    """The per-step qdldl update reads plain arrays (_RawCSC); it must give the same
    factorization as a scipy matrix with the same values."""
    pytest.importorskip("qdldl")
    import qdldl
    import scipy.sparse as sp

    from activesusp.solve import _RawCSC

    rng = np.random.default_rng(3)
    M = sp.random(40, 40, density=0.15, random_state=4)
    A = (M @ M.T + 40 * sp.eye(40)).tocsc()
    U = sp.triu(A).tocsc()
    b = rng.normal(size=40)
    s1 = qdldl.Solver(U, upper=True)
    s2 = qdldl.Solver(U, upper=True)
    U2 = (2.0 * U).tocsc()
    s1.update(U2, upper=True)
    s2.update(_RawCSC(U2.data, U2.indices, U2.indptr, U2.shape), upper=True)
    np.testing.assert_array_equal(s1.solve(b), s2.solve(b))
    np.testing.assert_allclose(s2.solve(b), np.linalg.solve((2.0 * A).toarray(), b), rtol=1e-12)
