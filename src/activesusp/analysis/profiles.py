r"""Profiles along y in the frame of reference of the stripes (MODEL.md section 7).

Alignment. Bands drift in y from frame to frame, so averaging lab-frame profiles would
wash them out. Each frame is shifted by ``s`` so that the dominant Fourier mode m of its
density lies at a fixed phase: with ``c_m = sum_j exp(2 pi i m y_j / Ly)`` the density
maximum of that mode is at ``y_0 = Ly arg(c_m) / (2 pi m)`` (mod Ly/m), and ``y' = y - y_0 +
Ly / (2m)`` (mod Ly) puts a band centre at ``Ly / (2m)``. ``m`` is the ``mode`` of
:class:`~activesusp.analysis.stripes.Stripes` (the same for all frames: the most common
one), or given.

Velocities. Under Lees-Edwards the image of a particle at ``y + n Ly`` moves at
``U_x + n gammadot Ly``; profiles therefore use the disturbance ``u = U_x - gammadot y``
(wrapped by multiples of gammadot Ly, which only a particle that crossed the boundary in
its last step needs) and report ``<U_x>(y') = gammadot y' + <u>(y')``, the velocity seen in the
frame that moves with the fluid at the shift. Bins: ``nbins`` over [0, Ly).

Results: ``y`` (B,), ``number_density`` (B,) particles per unit area, ``phi`` (B,) the exact
chord area fraction, ``ux`` and ``disturbance`` (B,), ``omega`` (B,) <Omega_z>,
``omega_rel`` (B,) <Omega_z / Omega_0> (NaN where Omega_0 is undefined), ``shifts`` (T,).
"""

from __future__ import annotations

import math

import numpy as np

from .averaging import block_average
from .frames import as_frame
from .stripes import Stripes, area_fraction_profile


def dominant_phase_shift(y: np.ndarray, ly: float, mode: int) -> float:
    """The shift y_0 - Ly/(2m) that puts the density maximum of mode m at Ly/(2m)."""
    c = np.exp(2j * np.pi * mode * np.asarray(y) / ly).sum()
    return float((ly * np.angle(c) / (2 * np.pi * mode) - ly / (2 * mode)) % ly)


class Profiles:
    """Frame-averaged profiles along y, aligned on the stripes (module docstring).

    Parameters: ``nbins`` number of bins; ``mode`` the Fourier mode to align on (None: the
    most frequent dominant mode of the frames); ``align`` False averages in the lab frame.
    """

    def __init__(self, nbins: int = 100, mode: int | None = None, align: bool = True):
        self.nbins = int(nbins)
        self.mode = mode
        self.align = bool(align)

    def compute(self, frames) -> "Profiles":
        frames = [as_frame(f) for f in (frames if isinstance(frames, (list, tuple)) else [frames])]
        if not frames:
            raise ValueError("Profiles.compute needs at least one frame")
        ly = frames[0].box.ly
        nb = self.nbins
        mode = self.mode
        if mode is None and self.align:
            st = Stripes()
            modes = [st.compute(f).mode for f in frames]
            mode = int(np.bincount(modes).argmax())
        self.used_mode = mode
        count = np.zeros(nb)
        phi = np.zeros(nb)
        sums = {k: np.zeros(nb) for k in ("disturbance", "omega", "omega_rel")}
        nrel = np.zeros(nb)
        area = 0.0
        self.shifts = np.zeros(len(frames))
        for t, f in enumerate(frames):
            y = f.y
            s = dominant_phase_shift(y, ly, mode) if self.align else 0.0
            self.shifts[t] = s
            yp = (y - s) % ly
            u = f.vel[:, 0] - f.rate * y
            if f.rate != 0.0:
                u -= f.rate * ly * np.round(u / (f.rate * ly))
            b = np.minimum((yp / ly * nb).astype(np.int64), nb - 1)
            count += np.bincount(b, minlength=nb)
            sums["disturbance"] += np.bincount(b, u, minlength=nb)
            sums["omega"] += np.bincount(b, f.omega, minlength=nb)
            if math.isfinite(f.omega0) and f.omega0 != 0.0:
                sums["omega_rel"] += np.bincount(b, f.omega / f.omega0, minlength=nb)
                nrel += np.bincount(b, minlength=nb)
            shifted = type(f)(box=f.box, pos=f.pos - [0.0, s], radius=f.radius)
            phi += area_fraction_profile(shifted, nb)[1]
            area += f.box.lx * ly / nb
        self.y = (np.arange(nb) + 0.5) * ly / nb
        self.number_density = count / area
        self.phi = phi / len(frames)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.disturbance = sums["disturbance"] / count
            self.omega = sums["omega"] / count
            self.omega_rel = sums["omega_rel"] / nrel
        rate = np.mean([f.rate for f in frames])
        self.ux = rate * self.y + self.disturbance
        return self


def edge_interior_spin(frames, depth: float = 2.0, relative: bool = True, **stripe_params) -> dict:
    """Mean spin of band-edge and band-interior particles over the striped frames.

    Edge particles: inside a band with the centre within ``depth`` (units of a) of the band
    edge (``Stripes.edge_mask``); interior: the other in-band particles. With ``relative``
    the spin is Omega_z / Omega_0 (where defined). Returns {"edge", "edge_err", "interior",
    "interior_err", "frames"}, means over frames with block-average errors."""
    st = Stripes(**stripe_params)
    edge, inner = [], []
    for fr in frames:
        f = as_frame(fr)
        if not st.compute(f).striped:
            continue
        w = f.omega / f.omega0 if relative and math.isfinite(f.omega0) and f.omega0 != 0 else f.omega
        e = st.edge_mask(depth)
        i = st.in_band & ~e
        edge.append(w[e].mean() if e.any() else np.nan)
        inner.append(w[i].mean() if i.any() else np.nan)
    me, ee, _ = block_average(edge)
    mi, ei, _ = block_average(inner)
    return {"edge": me, "edge_err": ee, "interior": mi, "interior_err": ei, "frames": len(edge)}
