"""Differential tests: cell-list kernels vs the brute-force NumPy oracle.

Also run with NUMBA_DISABLE_JIT=1 (pure Python execution of the same kernels).
"""

import numpy as np
import pytest

from activesusp._kernels.cells import build_pairs, min_image, pair_geometry
from activesusp.neighbors import perpendicular_heights
from activesusp.testing.reference_neighbors import (
    brute_force_pairs,
    min_image_ref,
    pair_geometry_ref,
    pair_set,
    shortest_image_ref,
)


def rot(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


BOXES = {
    "square": np.array([[10.0, 0.0], [0.0, 10.0]]),
    "slab": np.array([[30.0, 0.0], [0.0, 4.0]]),
    "le_half": np.array([[12.0, 0.5 * 9.0], [0.0, 9.0]]),
    "le_neg": np.array([[8.0, -0.37 * 14.0], [0.0, 14.0]]),
    "kr_rot": rot(0.7) @ np.array([[11.0, 3.0], [0.0, 8.0]]),
    "kr_flip": rot(2.9) @ np.array([[9.0, -4.0], [0.0, 13.0]]),
    "left_handed": np.array([[10.0, 2.0], [0.0, -7.0]]),
}


def sample(h, n, seed):
    s = np.random.default_rng(seed).random((n, 2))
    return s @ h.T


def check_pairs(pos, h, rc):
    hinv = np.linalg.inv(h)
    pi, pj = build_pairs(pos, h, hinv, rc)
    assert pi.dtype == np.int64 and pj.dtype == np.int64
    assert np.all(pi < pj)
    got = pair_set(pi, pj)
    assert len(got) == len(pi), "duplicate pairs"
    assert got == pair_set(*brute_force_pairs(pos, h, rc))
    return pi, pj


@pytest.mark.parametrize("name", sorted(BOXES))
# fractions of the smallest perpendicular height: many cells, 3, 2 and 1 cells, and
# ranges beyond the minimum-image limit (still consistent with fractional rounding)
@pytest.mark.parametrize("frac", [0.05, 0.2, 0.33, 0.49, 0.7, 1.3])
def test_build_pairs_matches_brute_force(name, frac):
    h = BOXES[name]
    rc = frac * min(perpendicular_heights(h))
    for seed in range(3):
        check_pairs(sample(h, 120, seed), h, rc)


def test_boundary_and_roundoff_positions():
    """Particles on cell/box boundaries and slightly outside [0, 1) are binned safely."""
    h = BOXES["kr_rot"]
    edge = np.array([0.0, 1e-16, -4e-16, 0.25, 0.5, 1 - 1e-16, 1 + 4e-16, 1 - 1e-9])
    s = np.array([[a, b] for a in edge for b in edge])
    s = np.vstack([s, np.random.default_rng(0).random((60, 2))])
    pos = s @ h.T
    for frac in (0.1, 0.25, 0.45):
        check_pairs(pos, h, frac * min(perpendicular_heights(h)))


def test_buffer_growth_dense():
    """Far more pairs than the initial buffer (8 N + 16): all pairs of a crowded box."""
    h = BOXES["le_half"]
    pos = sample(h, 60, 1)
    pi, _ = check_pairs(pos, h, 100.0)
    assert len(pi) == 60 * 59 // 2


def test_degenerate_inputs():
    h = BOXES["square"]
    hinv = np.linalg.inv(h)
    for pos in (np.zeros((0, 2)), np.ones((1, 2))):
        pi, pj = build_pairs(pos, h, hinv, 2.0)
        assert len(pi) == len(pj) == 0
    pos = sample(h, 20, 0)
    for rc in (0.0, -1.0):
        assert len(build_pairs(pos, h, hinv, rc)[0]) == 0


def test_tiny_cutoff_caps_cells():
    """A cutoff far below the spacing must not allocate (L / rc)^2 cells."""
    h = np.array([[1e4, 0.0], [0.0, 1e4]])
    pos = sample(h, 50, 3)
    pos[1] = pos[0] + [1e-9, 0.0]
    pi, pj = check_pairs(pos, h, 1e-6)
    assert pair_set(pi, pj) == {(0, 1)}


@pytest.mark.parametrize("name", sorted(BOXES))
def test_pair_geometry_and_shortest_image(name):
    h = BOXES[name]
    hinv = np.linalg.inv(h)
    pos = sample(h, 150, 7)
    rc = 0.49 * min(perpendicular_heights(h))
    pi, pj = build_pairs(pos, h, hinv, rc)
    assert len(pi) > 0
    rij, dist = pair_geometry(pos, h, hinv, pi, pj)
    rij_ref, dist_ref = pair_geometry_ref(pos, h, pi, pj)
    np.testing.assert_allclose(rij, rij_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dist, dist_ref, rtol=0, atol=1e-12)
    # below half the smallest height the fractional minimum image is the shortest image
    short = shortest_image_ref(pos[pj] - pos[pi], h, n_images=2)
    np.testing.assert_allclose(dist, np.hypot(short[:, 0], short[:, 1]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rij, short, rtol=0, atol=1e-10)


def test_min_image_scalar():
    rng = np.random.default_rng(5)
    for h in BOXES.values():
        hinv = np.linalg.inv(h)
        for dr in rng.uniform(-40, 40, (20, 2)):
            np.testing.assert_allclose(min_image(dr[0], dr[1], h, hinv), min_image_ref(dr, h), atol=1e-12)


def test_max_fractional_displacement_matches_reference():
    from activesusp._kernels.cells import max_fractional_displacement
    from activesusp.testing.reference_neighbors import max_fractional_displacement_ref

    rng = np.random.default_rng(2)
    h = np.array([[12.0, 3.0], [0.5, 9.0]])
    s0 = rng.random((50, 2))
    s = (s0 + rng.normal(0, 0.05, (50, 2))) % 1.0  # some particles wrapped across the cell
    assert max_fractional_displacement(s, s0, h) == pytest.approx(max_fractional_displacement_ref(s, s0, h), rel=1e-12)


def test_norm2_is_the_largest_singular_value():
    from activesusp._kernels.cells import norm2

    rng = np.random.default_rng(4)
    for m in [np.zeros((2, 2)), np.eye(2), np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.5, 0.0], [0.0, -0.5]])] + \
            [rng.normal(size=(2, 2)) * 10 ** rng.uniform(-3, 3) for _ in range(50)]:
        assert norm2(m) == pytest.approx(np.linalg.norm(m, 2), rel=1e-12, abs=1e-300)
