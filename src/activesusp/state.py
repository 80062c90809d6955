"""Particle state: arrays only (positions, radii, angles, velocities, history).

Positions are stored wrapped into the cell together with integer lattice images, so the
unwrapped position is ``pos + image @ box.h.T``; it stays continuous through wraps and
through Lees-Edwards lattice reductions (the images are transformed with the reduction).
Interaction plugins keep their own per-run state (e.g. contact stretches) in ``extra``,
which checkpoints save and restore.
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .box import Box

#: Random close packing of disks in 2D (bidisperse, O'Hern et al. PRE 68, 011306 (2003)).
PHI_RCP_2D = 0.84


from .errors import ConfigurationError  # noqa: E402,F401 (re-exported)


def _f2(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


@attrs.define(eq=False)
class State:
    """Arrays describing N disks in a periodic cell.

    Attributes
    ----------
    pos : (N, 2) float    wrapped centres, units of a
    radius : (N,) float   radii
    box : Box
    typeid : (N,) int     species index (for output/colouring)
    angle : (N,) float    orientation angle about z (for pictures)
    vel : (N, 2) float    lab-frame velocity of the last step
    omega : (N,) float    angular velocity Omega_z of the last step
    image : (N, 2) int    lattice images (unwrapped = pos + image @ h.T)
    time, strain : float; step : int
    extra : dict[str, ndarray]  plugin state (checkpointed)
    """

    pos: np.ndarray = attrs.field(converter=_f2)
    radius: np.ndarray = attrs.field(converter=_f2)
    box: Box
    typeid: np.ndarray = attrs.field(default=None)
    angle: np.ndarray = attrs.field(default=None)
    vel: np.ndarray = attrs.field(default=None)
    omega: np.ndarray = attrs.field(default=None)
    image: np.ndarray = attrs.field(default=None)
    time: float = 0.0
    strain: float = 0.0
    step: int = 0
    extra: dict = attrs.field(factory=dict)

    def __attrs_post_init__(self):
        n = self.n
        if self.pos.shape != (n, 2):
            raise ValueError(f"pos must have shape (N, 2), got {self.pos.shape}")
        if self.radius.shape != (n,):
            raise ValueError(f"radius must have shape ({n},), got {self.radius.shape}")
        if n and not np.all(self.radius > 0):
            raise ConfigurationError("all radii must be positive")
        if self.typeid is None:
            self.typeid = np.zeros(n, dtype=np.int32)
        if self.angle is None:
            self.angle = np.zeros(n)
        if self.vel is None:
            self.vel = np.zeros((n, 2))
        if self.omega is None:
            self.omega = np.zeros(n)
        if self.image is None:
            self.pos, self.image = self.box.wrap(self.pos)

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    @property
    def area_fraction(self) -> float:
        return float(np.pi * np.sum(self.radius**2) / self.box.area)

    def unwrapped(self) -> np.ndarray:
        return self.pos + self.image @ self.box.h.T

    def copy(self) -> "State":
        return State(
            pos=self.pos.copy(), radius=self.radius.copy(), box=self.box.copy(),
            typeid=self.typeid.copy(), angle=self.angle.copy(), vel=self.vel.copy(),
            omega=self.omega.copy(), image=self.image.copy(), time=self.time,
            strain=self.strain, step=self.step,
            extra={k: np.array(v, copy=True) for k, v in self.extra.items()},
        )

    # named constructors ----------------------------------------------------------------------
    @classmethod
    def random(
        cls,
        n: int,
        phi: float,
        radii=(1.0,),
        fractions=None,
        seed: int = 0,
        aspect: float = 1.0,
        min_gap: float = 1e-4,
        packing: str = "relax",
    ) -> "State":
        """Random non-overlapping disks at area fraction ``phi`` (deterministic by seed).

        ``radii``/``fractions`` give a discrete size distribution by number, e.g. the
        50:50 bidisperse 1 : 1.4 mixture is ``radii=(1.0, 1.4), fractions=(0.5, 0.5)``.
        Every surface gap ends >= ``min_gap`` (relative to the radius). ``packing`` picks how
        the disks are placed (three different random states, for the convergence study of the
        initial condition, docs/convergence.md):

        - ``"relax"`` (default): uniformly at random at the target density, then the overlaps
          removed by overdamped relaxation of a harmonic overlap energy with radii inflated by
          ``1 + min_gap/2`` (disks pushed apart end at near contact: an excess of close pairs);
        - ``"rsa"``: random sequential addition (largest disks first; no disk ever moves;
          ``_kernels.packing``); possible only below its jamming limit, 0.547 for equal disks
          (Hinrichsen, Feder & Jossang 1986), and slow close to it;
        - ``"compress"``: ``"relax"`` at a dilute phi/5, then compressed affinely in steps of
          0.01 in phi, the overlaps relaxed after each (a slow compression from a dilute gas).
        """
        if packing not in PACKINGS:
            raise ConfigurationError(f"system.packing={packing!r} is not one of {', '.join(PACKINGS)}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
            raise ConfigurationError(f"system.n={n!r} must be an integer number of particles")
        n = int(n)
        if n < 1:
            raise ConfigurationError(f"system.n={n} must be a positive integer")
        if not (0.0 < phi < PHI_RCP_2D):
            raise ConfigurationError(
                f"system.phi={phi} is outside (0, {PHI_RCP_2D}): random configurations exist only "
                f"below random close packing in 2D; choose 0 < phi < {PHI_RCP_2D}"
            )
        radii = np.asarray(radii, dtype=np.float64).ravel()
        if radii.size == 0 or np.any(radii <= 0):
            raise ConfigurationError(f"system.radii={radii.tolist()} must be positive numbers")
        if fractions is None:
            fractions = np.full(radii.size, 1.0 / radii.size)
        fractions = np.asarray(fractions, dtype=np.float64).ravel()
        if fractions.shape != radii.shape or np.any(fractions < 0) or not math.isclose(fractions.sum(), 1.0, rel_tol=1e-9):
            raise ConfigurationError(
                f"system.fractions={fractions.tolist()} must be non-negative, one per radius, summing to 1"
            )
        counts = np.floor(fractions * n).astype(int)
        counts[np.argmax(fractions)] += n - counts.sum()
        typeid = np.repeat(np.arange(radii.size), counts).astype(np.int32)
        radius = radii[typeid]
        area = np.pi * np.sum(radius**2) / phi
        box = Box.from_area(area, aspect)
        if 2.0 * radius.max() * (1 + min_gap) >= 0.5 * min(box.lx, box.ly):
            raise ConfigurationError(
                f"system.n={n} is too small for this box: the largest disk does not fit twice "
                "across it; use more particles"
            )
        rng = np.random.default_rng(seed)
        if packing == "rsa":
            pos = _rsa(rng, radius, box.lx, box.ly, phi, min_gap)
        elif packing == "compress":
            pos = _compress(rng, radius, box.lx, box.ly, phi, min_gap)
        else:
            pos = rng.random((n, 2)) * [box.lx, box.ly]
            pos = _relax_overlaps(pos, radius * (1 + 0.5 * min_gap), box.lx, box.ly, phi)
        return cls(pos=pos, radius=radius, box=box, typeid=typeid)


#: the initial packings of :meth:`State.random`
PACKINGS = ("relax", "rsa", "compress")
#: RSA gives up after this many candidates per disk (the coverage then is within ~1e-3 of its
#: jamming limit)
RSA_ATTEMPTS_PER_DISK = 200_000


def _rsa(rng, radius, lx, ly, phi, min_gap):
    """Random sequential addition (``_kernels.packing.rsa_fill``), largest disks first."""
    from ._kernels.packing import rsa_fill

    n = radius.shape[0]
    order = np.argsort(-radius, kind="stable")
    r = radius[order]
    width = 2.0 * r.max() * (1.0 + 0.5 * min_gap)
    ncx, ncy = max(1, int(lx // width)), max(1, int(ly // width))
    head = np.full(ncx * ncy, -1, dtype=np.int64)
    nxt = np.full(n, -1, dtype=np.int64)
    pos = np.zeros((n, 2))
    placed, tried = 0, 0
    batch = max(4 * n, 10_000)
    while placed < n:
        if tried > RSA_ATTEMPTS_PER_DISK * n:
            raise ConfigurationError(
                f"system.phi={phi}: random sequential addition placed only {placed} of {n} disks "
                f"(phi {phi * placed / n:.4f}) after {tried} attempts; RSA jams near 0.547 for equal disks: "
                "choose a lower phi or system.packing = 'relax'")
        cand = rng.random((batch, 2)) * [lx, ly]
        placed, used = rsa_fill(cand, r, pos, placed, lx, ly, ncx, ncy, head, nxt, min_gap)
        tried += used
    out = np.empty_like(pos)
    out[order] = pos
    return out


def _compress(rng, radius, lx, ly, phi, min_gap, dphi=0.01):
    """A dilute relaxed state at phi / 5, compressed affinely to phi in steps of ``dphi``."""
    a = radius * (1 + 0.5 * min_gap)
    phi_k = phi / 5.0
    s = math.sqrt(phi / phi_k)  # box scale of the dilute state
    pos = rng.random((radius.shape[0], 2)) * [lx * s, ly * s]
    pos = _relax_overlaps(pos, a, lx * s, ly * s, phi_k)
    while phi_k < phi:
        nxt = min(phi, phi_k + dphi)
        s_new = math.sqrt(phi / nxt)
        pos *= s_new / s
        s, phi_k = s_new, nxt
        pos = _relax_overlaps(pos, a, lx * s, ly * s, phi_k)
    return pos


def _relax_overlaps(pos, radius, lx, ly, phi, max_iter=20000):
    """Remove overlaps by Jacobi relaxation of the harmonic overlap energy (rectangular box)."""
    from scipy.spatial import cKDTree

    L = np.array([lx, ly])
    rmax = 2.0 * radius.max()
    for it in range(max_iter):
        pos %= L
        tree = cKDTree(pos, boxsize=L)
        pairs = tree.query_pairs(rmax, output_type="ndarray")
        if len(pairs) == 0:
            return pos
        i, j = pairs[:, 0], pairs[:, 1]
        d = pos[j] - pos[i]
        d -= L * np.round(d / L)
        r = np.sqrt(np.einsum("ij,ij->i", d, d))
        ov = radius[i] + radius[j] - r
        m = ov > 0
        if not np.any(m):
            return pos
        i, j, d, r, ov = i[m], j[m], d[m], r[m], ov[m]
        r = np.where(r > 0, r, 1e-12)
        push = (0.5 * ov + 1e-12)[:, None] * d / r[:, None]
        disp = np.zeros_like(pos)
        np.add.at(disp, i, -push)
        np.add.at(disp, j, push)
        pos += 0.9 * disp
    raise ConfigurationError(
        f"system.phi={phi}: could not remove overlaps after {max_iter} relaxation sweeps; "
        "choose a lower area fraction"
    )
