r"""The pair experiment (MODEL.md section 7; the study's Fig. 2c).

Two equal rotors A and B (radius a = 1) in simple shear ``U_inf = (gammadot y, 0)``, B at
the centre of a large square box, A upstream and above it:

    r_A - r_B = (-x0, offset)   at strain 0,

so the flow carries A over B at the relative speed ``gammadot * offset``. Both carry the
active torque ``T~_A`` (relative units, positive = counter-rotating). The run uses the full
model available: stokes_drag + frictional_contact + active_torque, plus "lubrication" when a
plugin of that name is registered. The box side (default 60 a) keeps periodic images
(including the Lees-Edwards ones) out of range. The run lasts until the affine motion has
carried A to ``+x0`` past B: strain ``2 x0 / offset``.

Without hydrodynamic interactions a passive pair (T~_A = 0) passes affinely until contact,
slides around the contact circle r = 2a and leaves on the line above, so the offset after
passing is >= the initial one; the midpoint of the pair stays at rest (equal and opposite
forces on equal disks; ``mid`` stays 0): A's trajectory relative to B is the point reflection of B's
relative to A.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PairTrajectory:
    """Relative trajectory of A w.r.t. B: ``strain`` (T,), ``rel`` (T,2) = r_A - r_B
    (minimum image, units of a), ``mid`` (T,2) the displacement of the pair midpoint from its affine motion,
    ``omega`` (T,2) Omega_z of A and B, ``torque`` T~_A, ``interactions`` used."""

    torque: float
    strain: np.ndarray
    rel: np.ndarray
    mid: np.ndarray
    omega: np.ndarray
    interactions: tuple

    @property
    def initial_offset(self) -> float:
        return float(self.rel[0, 1])

    @property
    def final_offset(self) -> float:
        return float(self.rel[-1, 1])

    @property
    def min_distance(self) -> float:
        return float(np.hypot(self.rel[:, 0], self.rel[:, 1]).min())


class _Recorder:
    def __init__(self, every):
        self.every, self.rows, self.next = every, [], 0.0

    def start(self, sim):
        self._record(sim)

    def observe(self, sim):
        if sim.state.strain >= self.next:
            self._record(sim)

    def finish(self, sim, status):
        self._record(sim)

    def _record(self, sim):
        st = sim.state
        rel = st.box.min_image(st.pos[0] - st.pos[1])
        mid = st.pos[1] + 0.5 * rel
        if not self.rows:
            self.mid0 = mid.copy()
        # midpoint relative to its affine motion x -> x + strain * y0 (simple shear, rate 1)
        mid = st.box.min_image(mid - self.mid0 - [st.strain * self.mid0[1], 0.0])
        self.rows.append((st.strain, rel[0], rel[1], mid[0], mid[1], st.omega[0], st.omega[1]))
        self.next = st.strain + self.every


def pair_interactions(torque: float, lubrication: bool | None = None, **contact_params):
    """The interaction list of the pair experiment (module docstring)."""
    from ..interactions import ActiveTorque, FrictionalContact, StokesDrag
    from ..plugins import interaction_registry

    use_lub = ("lubrication" in interaction_registry()) if lubrication is None else lubrication
    inters = [StokesDrag()]
    if use_lub:
        inters.append(interaction_registry()["lubrication"]())
    inters += [FrictionalContact(**contact_params), ActiveTorque(torque=float(torque))]
    return inters


def check_pair(torque: float = 0.0, offset: float = 1.0, x0: float = 6.0, box: float = 60.0,
               flag: str = "") -> None:
    """Raise ValueError, naming the parameter and its allowed range, unless the pair
    experiment is meaningful: a finite ``torque``; ``0 < offset < box/4`` (A starts above B,
    so the shear carries it over B: with offset <= 0 it never passes, and the run lasts a
    strain 2 x0/offset); ``0 < x0 < box/4`` (A starts upstream of B); the rotors apart at
    the start (|r_A - r_B| >= 2a); box/4 keeps the periodic images out of range. ``flag``
    prefixes the names (``"--"`` for the command line)."""
    import math

    limit = box / 4
    for name, v in (("torques" if flag else "torque", torque), ("offset", offset), ("x0", x0)):
        if not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
            raise ValueError(f"{flag}{name} {v!r}: must be a finite number")
    if not 0 < offset < limit:
        raise ValueError(f"{flag}offset {offset:g}: the initial y offset of A above B must be in (0, {limit:g}) "
                         f"(units of a; > 0 so the shear carries A over B, < box/4 = {limit:g} to keep the "
                         "periodic images away)")
    if not 0 < x0 < limit:
        raise ValueError(f"{flag}x0 {x0:g}: the initial upstream distance of A from B must be in (0, {limit:g}) "
                         f"(units of a; > 0 so A starts upstream and passes B, < box/4 = {limit:g} to keep the "
                         "periodic images away)")
    r0 = math.hypot(x0, offset)
    if r0 < 2.0:
        raise ValueError(f"{flag}x0 {x0:g} with {flag}offset {offset:g}: the rotors would overlap at the start "
                         f"(distance {r0:.3g} < 2a, the contact distance); make sqrt(x0^2 + offset^2) >= 2")


def pair_trajectory(torque: float, offset: float = 1.0, x0: float = 6.0, box: float = 60.0,
                    strain: float | None = None, record_every: float = 0.01,
                    max_displacement: float = 5e-3, lubrication: bool | None = None,
                    **contact_params) -> PairTrajectory:
    """One pair run at ``T~_A = torque`` (module docstring); returns its PairTrajectory."""
    from ..box import Box
    from ..flows import SimpleShear
    from ..integrate import IntegratorSpec
    from ..simulation import Simulation
    from ..state import State

    check_pair(torque, offset, x0, box)
    c = np.array([box / 2, box / 2])
    pos = np.array([c + [-x0 / 2, offset / 2], c - [-x0 / 2, offset / 2]])
    st = State(pos=pos, radius=np.ones(2), box=Box.square(box))
    rec = _Recorder(record_every)
    inters = pair_interactions(torque, lubrication, **contact_params)
    sim = Simulation(st, SimpleShear(rate=1.0), inters, observers=[rec],
                     integrator=IntegratorSpec(max_displacement=max_displacement))
    sim.run(strain=2.0 * x0 / offset if strain is None else strain)
    a = np.array(rec.rows)
    return PairTrajectory(torque=float(torque), strain=a[:, 0], rel=a[:, 1:3], mid=a[:, 3:5],
                          omega=a[:, 5:7], interactions=tuple(i.name for i in inters))


def pair_trajectories(torques, offset: float = 1.0, **kwargs) -> dict[float, PairTrajectory]:
    """:func:`pair_trajectory` for each T~_A in ``torques``: {T~_A: PairTrajectory}."""
    return {float(t): pair_trajectory(t, offset=offset, **kwargs) for t in torques}


def save_pair_trajectories(path, trajs: dict) -> None:
    """Write the trajectories as one CSV: torque, strain, dx, dy, omega_A, omega_B."""
    rows = [np.column_stack([np.full(p.strain.size, t), p.strain, p.rel, p.omega]) for t, p in trajs.items()]
    np.savetxt(path, np.concatenate(rows), delimiter=",", header="torque,strain,dx,dy,omega_A,omega_B",
               comments="", fmt="%.10g")

