"""Properties every interaction must have, as one call for a plugin author:

    from activesusp.testing import check_interaction
    check_interaction(MyPlugin(strength=2.0))          # in a test: raises AssertionError

and :class:`CentralPairLaw`, a base class that turns a scalar pair law ``f(r, a_i, a_j)`` (and
optionally its energy) into a complete pairwise plugin: the loop, the scatter into forces, the
per-pair forces for the stress virial and the energy for the power balance are done for it.

The properties, on random configurations that Hypothesis draws (seed, size mixture, a small
random velocity field), each named in the failure:

1. **forces = pair forces** (Newton's third law and a stress consistent with the forces): the
   forces and torques the interaction gives the solve (``forces`` and the affine part of
   ``resistance``, minus its blocks times the velocities) are the scatter of its
   ``pair_forces``, equal and opposite on each pair, so their sum vanishes and the stress virial
   is that of the forces the dynamics used;
2. **frame indifference**: rotating the configuration by 90 degrees in a square box (no flow)
   rotates every pair force;
3. **declared cutoff**: a pair farther apart than ``cutoff(radius)`` (up to 1.5 a beyond it)
   feels nothing;
4. **energy** (for ``conservative`` interactions): ``E(x + eps v) - E(x) = -eps sum F . v``
   (central differences, to O(eps^2));
5. **state restored** (for ``stateful`` interactions): ``restore_state(save_state())`` after an
   ``advance`` leaves its attributes and ``state.extra`` entries as they were (the predictor).
"""

from __future__ import annotations

import copy

import numpy as np

from ..interactions.base import Interaction


def _simulation(interaction, state, flow):
    from ..interactions import StokesDrag
    from ..simulation import Simulation

    inter = copy.deepcopy(interaction)
    inter.sim = None
    scene = [inter] if inter.one_body_resistance else [StokesDrag(), inter]
    return Simulation(state, flow, scene, solver="direct" if inter.pair_resistance else "auto"), inter


class _Reach(Interaction):
    """No force; widens the neighbour list so that the cutoff check sees pairs beyond it."""

    name = "check_interaction_reach"
    pairwise = True

    def __init__(self, reach):
        super().__init__()
        self.reach = reach

    def cutoff(self, radius):
        return self.reach


def _own_forces(sim, inter, ctx, delta):
    """Per-particle force (N, 2) and torque (N,) of ``inter`` alone for the velocities ``delta``:
    its right-hand side and its blocks times the velocities (what the solve balances)."""
    n = ctx.n
    F, T = np.zeros((n, 2)), np.zeros(n)
    diag = np.zeros((n, 3, 3))
    blocks = np.zeros((ctx.pi.shape[0], 6, 6))
    if inter.one_body_resistance or inter.pair_resistance:
        inter.resistance(ctx, diag, blocks, F, T)
    if inter.rhs:
        inter.forces(ctx, F, T)
    d = delta.reshape(-1, 3)
    F -= np.einsum("kab,kb->ka", diag, d)[:, :2]
    T -= np.einsum("kab,kb->ka", diag, d)[:, 2]
    if ctx.pi.size:
        v = np.concatenate([d[ctx.pi], d[ctx.pj]], axis=1)
        bv = np.einsum("pab,pb->pa", blocks, v)
        np.subtract.at(F, ctx.pi, bv[:, 0:2])
        np.subtract.at(T, ctx.pi, bv[:, 2])
        np.subtract.at(F, ctx.pj, bv[:, 3:5])
        np.subtract.at(T, ctx.pj, bv[:, 5])
    return F, T


def _state(seed, n, phi, radii):
    from ..state import State

    return State.random(n, phi, radii=radii, seed=seed)


def check_interaction(interaction: Interaction, *, n: int = 24, phi: float = 0.45, radii=((1.0,), (1.0, 1.4)),
                      max_examples: int = 15, rtol: float = 1e-9, compress: float = 0.98) -> None:
    """Check the properties of the module docstring on ``max_examples`` random configurations
    (``n`` particles at area fraction ``phi``, each size mixture of ``radii``; the configuration
    is compressed by ``compress`` so that contact laws see overlapping pairs). Raises
    AssertionError naming the property, the configuration seed and the size of the violation."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from ..flows import Quiescent, SimpleShear

    @settings(max_examples=max_examples, deadline=None, derandomize=True, report_multiple_bugs=False,
              suppress_health_check=list(HealthCheck))
    @given(seed=st.integers(0, 10_000), mix=st.sampled_from(list(radii)), rate=st.sampled_from([1.0, -1.0, 0.5]))
    def properties(seed, mix, rate):
        state = _state(seed, n, phi, tuple(mix))
        state.pos = state.pos * compress
        state.box = type(state.box)(state.box.h * compress)
        sim, inter = _simulation(interaction, state, SimpleShear(rate=rate))
        ctx = sim.context()
        rng = np.random.default_rng(seed)
        delta = 0.3 * rng.standard_normal(3 * ctx.n)
        scale = 1.0
        if inter.pairwise:
            f = inter.pair_forces(ctx, delta)
            if f is not None:
                F, T = _own_forces(sim, inter, ctx, delta)
                scale = max(1.0, float(np.abs(F).max()), float(np.abs(f).max()) if f.size else 0.0)
                Fs = np.zeros_like(F)
                np.add.at(Fs, ctx.pi, f)
                np.subtract.at(Fs, ctx.pj, f)
                err = float(np.abs(F - Fs).max())
                assert err <= rtol * scale, (
                    f"{inter.name}: forces != scatter of pair_forces (Newton's third law / stress consistency): "
                    f"max diff {err:.3g} (scale {scale:.3g}), seed {seed}, radii {mix}")
                tot = float(np.abs(F.sum(axis=0)).max())
                assert tot <= rtol * scale * ctx.n, f"{inter.name}: total force {tot:.3g} != 0, seed {seed}"
        # 3. the declared cutoff: pairs up to 1.5 a beyond it must feel nothing
        if inter.pairwise:
            from ..interactions import StokesDrag
            from ..simulation import Simulation

            cut = inter.cutoff(sim.state.radius)
            wide_inter = copy.deepcopy(interaction)
            wide_inter.sim = None
            drag = [] if wide_inter.one_body_resistance else [StokesDrag()]
            wide = Simulation(sim.state, SimpleShear(rate=rate), drag + [wide_inter, _Reach(cut + 1.5)],
                              solver="direct" if wide_inter.pair_resistance else "auto")
            wctx = wide.context()
            fw = wide_inter.pair_forces(wctx, delta)
            if fw is not None:
                far = wctx.dist > cut
                worst = float(np.abs(fw[far]).max()) if far.any() else 0.0
                assert worst == 0.0, f"{inter.name}: a pair beyond cutoff(radius) = {cut:g} feels {worst:.3g}, seed {seed}"
        # 2. frame indifference (no flow): a 90-degree rotation of a square box
        if inter.pairwise:
            st0 = _state(seed, n, phi, tuple(mix))
            st0.pos = st0.pos * compress
            st0.box = type(st0.box)(st0.box.h * compress)
            L = st0.box.lx
            sim_a, ia = _simulation(interaction, st0, Quiescent())
            ctx_a = sim_a.context()
            rot = st0.copy()
            c = 0.5 * L
            rot.pos = np.stack([c - (st0.pos[:, 1] - c), st0.pos[:, 0]], axis=1) % L
            sim_b, ib = _simulation(interaction, rot, Quiescent())
            ctx_b = sim_b.context()
            z = np.zeros(3 * ctx_a.n)
            Fa, _ = _own_forces(sim_a, ia, ctx_a, z)
            Fb, _ = _own_forces(sim_b, ib, ctx_b, z)
            Ra = np.stack([-Fa[:, 1], Fa[:, 0]], axis=1)
            s2 = max(1.0, float(np.abs(Fa).max()))
            err = float(np.abs(Ra - Fb).max())
            assert err <= 1e3 * rtol * s2, f"{inter.name}: forces do not rotate with the configuration: {err:.3g}, seed {seed}"
        # 4. energy
        if inter.conservative:
            e = inter.energy(ctx)
            assert e is not None, f"{inter.name}: conservative but energy(ctx) is None"
            v = rng.standard_normal((ctx.n, 2))
            eps = 1e-6
            F, _ = _own_forces(sim, inter, ctx, np.zeros(3 * ctx.n))

            def energy_at(s):
                moved = sim.state.copy()
                moved.pos = sim.state.pos + s * v
                return inter.energy(sim.context(moved, refresh_pairs=False))

            de = (energy_at(eps) - energy_at(-eps)) / (2 * eps)
            work = -float(np.sum(F * v))
            assert abs(de - work) <= 1e-5 * max(1.0, abs(work)), (
                f"{inter.name}: dE/ds {de:.8g} != -F.v {work:.8g} (energy inconsistent with the forces), seed {seed}")
        # 5. state restored around a predictor's advance
        if inter.stateful:
            before_attrs = {k: copy.deepcopy(val) for k, val in vars(inter).items() if k not in ("sim", "spec")}
            before_extra = {k: np.array(val, copy=True) for k, val in sim.state.extra.items()
                            if k.startswith(inter.name + ".")}
            saved = inter.save_state()
            moved = sim.state.copy()
            moved.pos = moved.pos + 1e-3 * rng.standard_normal(moved.pos.shape)
            inter.advance(ctx, sim.context(moved, refresh_pairs=False), delta, 1e-3)
            inter.restore_state(saved)
            after_extra = {k: val for k, val in sim.state.extra.items() if k.startswith(inter.name + ".")}
            assert set(after_extra) == set(before_extra), f"{inter.name}: restore_state left state.extra keys changed"
            for k, val in before_extra.items():
                assert np.array_equal(np.asarray(after_extra[k]), val), f"{inter.name}: restore_state did not restore {k}"
            for k, val in before_attrs.items():
                now = getattr(inter, k, None)
                if isinstance(val, np.ndarray):
                    assert np.array_equal(now, val), f"{inter.name}: restore_state did not restore .{k}"

    properties()


class CentralPairLaw(Interaction):
    """A central pair force from a scalar law (the JAX-MD way). Subclass it and define

    ``law(r, a_i, a_j) -> (f, u)``: arrays over pairs of the repulsive force magnitude f (> 0
    pushes the pair apart) and, optionally, the pair energy u (return ``(f, None)`` without one;
    with one the interaction is ``conservative``); and ``range(radius)``: the largest centre
    distance at which the law acts (the cutoff).

    The base class does the rest with vectorized NumPy over the neighbour pairs: the forces
    ``F_i -= f n_ij``, ``F_j += f n_ij``, the per-pair forces for the stress virial, the energy
    for the power balance; ``check_interaction`` then passes for any smooth law.
    """

    pairwise = True
    rhs = True
    conservative = True

    def law(self, r, ai, aj):  # pragma: no cover - the subclass's
        raise NotImplementedError

    def range(self, radius) -> float:  # pragma: no cover - the subclass's
        raise NotImplementedError

    def cutoff(self, radius):
        return float(self.range(radius))

    def _pairs(self, ctx):
        a = ctx.radius
        f, u = self.law(ctx.dist, a[ctx.pi], a[ctx.pj])
        on = ctx.dist < self.cutoff(a)
        f = np.where(on, f, 0.0)
        u = None if u is None else np.where(on, u, 0.0)
        return -(f / ctx.dist)[:, None] * ctx.rij, u

    def forces(self, ctx, F, T):
        fij, _ = self._pairs(ctx)
        for c in range(2):
            F[:, c] += np.bincount(ctx.pi, fij[:, c], minlength=ctx.n) - np.bincount(ctx.pj, fij[:, c], minlength=ctx.n)

    def pair_forces(self, ctx, delta):
        return self._pairs(ctx)[0]

    def energy(self, ctx):
        _, u = self._pairs(ctx)
        return None if u is None else float(np.sum(u))
