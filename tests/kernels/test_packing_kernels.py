"""Random sequential addition: the cell-list kernel against the all-pairs NumPy reference, and
the packings of ``State.random`` (exact area fraction, no overlap, determinism, refusal above the
RSA jamming limit). Runs with and without numba (CI repeats tests/kernels without JIT)."""

from __future__ import annotations

import numpy as np
import pytest

from activesusp import State
from activesusp._kernels.packing import rsa_fill
from activesusp.state import ConfigurationError
from activesusp.testing import reference_packing as R


@pytest.mark.parametrize("lx,ly,radii", [(20.0, 14.0, (1.0,)), (9.0, 7.0, (1.0, 1.4)), (30.0, 30.0, (0.5, 1.5))])
def test_rsa_kernel_matches_reference(lx, ly, radii):
    rng = np.random.default_rng(5)
    n = 60
    radius = np.sort(np.asarray(radii)[rng.integers(0, len(radii), n)])[::-1].copy()
    cand = rng.random((3000, 2)) * [lx, ly]
    gap = 1e-3
    width = 2.0 * radius.max() * (1 + 0.5 * gap)
    ncx, ncy = max(1, int(lx // width)), max(1, int(ly // width))
    pos = np.zeros((n, 2))
    head = np.full(ncx * ncy, -1, dtype=np.int64)
    nxt = np.full(n, -1, dtype=np.int64)
    k, used = rsa_fill(cand, radius, pos, 0, lx, ly, ncx, ncy, head, nxt, gap)
    pr, kr, usedr = R.rsa_fill(cand, radius, np.zeros((n, 2)), 0, lx, ly, gap)
    assert (k, used) == (kr, usedr)
    assert k > 5  # the check is not vacuous
    np.testing.assert_array_equal(pos[:k], pr[:k])


def _min_gap(st):
    d = st.pos[:, None, :] - st.pos[None, :, :]
    L = np.array([st.box.lx, st.box.ly])
    d -= L * np.round(d / L)
    r = np.sqrt((d ** 2).sum(-1))
    g = (r - st.radius[:, None] - st.radius[None, :]) / np.minimum(st.radius[:, None], st.radius[None, :])
    return g[~np.eye(st.n, dtype=bool)].min()


@pytest.mark.parametrize("packing", ["relax", "rsa", "compress"])
@pytest.mark.parametrize("radii", [(1.0,), (1.0, 1.4)])
def test_packings_are_overlap_free_at_the_exact_area_fraction(packing, radii):
    st = State.random(150, 0.5, radii=radii, seed=3, packing=packing)
    assert np.pi * np.sum(st.radius ** 2) / (st.box.lx * st.box.ly) == pytest.approx(0.5, rel=1e-12)
    assert _min_gap(st) >= 1e-4 * (1 - 1e-9)
    again = State.random(150, 0.5, radii=radii, seed=3, packing=packing)
    np.testing.assert_array_equal(st.pos, again.pos)
    assert not np.array_equal(st.pos, State.random(150, 0.5, radii=radii, seed=4, packing=packing).pos)


def test_packings_differ_in_their_close_pairs():
    """Relaxation leaves the pushed-apart disks at near contact; RSA places them at random
    distances: RSA has far fewer pairs within 1% of a diameter of contact."""
    def close_pairs(st):
        d = st.pos[:, None, :] - st.pos[None, :, :]
        L = np.array([st.box.lx, st.box.ly])
        d -= L * np.round(d / L)
        r = np.sqrt((d ** 2).sum(-1))[np.triu_indices(st.n, 1)]
        return int(np.count_nonzero(r < 2.02))

    relax, rsa = (close_pairs(State.random(400, 0.5, seed=1, packing=p)) for p in ("relax", "rsa"))
    assert rsa < 0.5 * relax


def test_rsa_refuses_beyond_its_jamming_limit(monkeypatch):
    import activesusp.state as S

    monkeypatch.setattr(S, "RSA_ATTEMPTS_PER_DISK", 2000)
    with pytest.raises(ConfigurationError, match="system.phi=0.6.*random sequential addition.*0.547"):
        State.random(60, 0.6, seed=1, packing="rsa")
    with pytest.raises(ConfigurationError, match="system.packing='grid'"):
        State.random(60, 0.5, packing="grid")
