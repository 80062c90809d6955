r"""Stripes: bands of rotors parallel to the flow (MODEL.md section 7).

Profile. The area-fraction profile along y is exact for disks: a disk of radius a_j at
height y_j covers a chord ``2 sqrt(a_j^2 - (y - y_j)^2)`` of the horizontal line at y, and
every horizontal line crosses the Lees-Edwards cell over the length Lx whatever the tilt,
so

    phi(y) = (1 / Lx) sum_j 2 sqrt(max(0, a_j^2 - (y - y_j)^2))        (periodic in Ly)

integrates to the mean area fraction. ``phi_s(y)`` is phi(y) convolved (periodically) with
a Gaussian of standard deviation ``smoothing``.

Structure factor. ``S(k) = |sum_j exp(-i k . r_j)|^2 / N`` on wavevectors of the reciprocal
lattice of the cell, ``k = 2 pi h^-T m`` (m integer), so S does not depend on the periodic
image chosen for any particle. The pure-y vectors ``k = (0, 2 pi m / Ly)`` are lattice
vectors at any tilt and only see y, so the band signal ``S_y = S(0, k*)`` is unchanged by
the tilt and by x-translations. The band wavenumber ``k* = 2 pi m* / Ly`` is the dominant
y mode, ``m* = argmax_{1 <= m <= Ly / 4a} S(0, 2 pi m / Ly)`` (a band plus a gap is at least
two diameters). The comparator ``S_x`` is the mean of S over the lattice vectors of the
same shell ``| |k| - k* | <= pi / max(Lx, Ly)`` within 30 degrees of the x axis.

Verdict. ``striped`` is True when, all at once,

    S_y / S_hom >= s_threshold,   S_y / S_x >= s_threshold,   contrast >= contrast_threshold

with ``S_hom = 1`` (uncorrelated positions; a dense homogeneous fluid lies below 1, so this is
conservative), ``contrast = std_y(phi_s) / mean_y(phi_s)`` and defaults 10 and 0.3. In a
homogeneous state every S(k) fluctuates about a value <= O(1) (exponentially distributed),
so S_y >= 10 over the ~Ly/4 modes searched happens with probability ~ (Ly/4) e^-10 < 1e-2;
bands of N_b particles put S_y ~ N |c_1|^2 = O(N). The comparison with S_x rules out an
isotropic density fluctuation (a cluster, a crystallite) and the contrast a weak density
wave. Counting runs of a smoothed profile alone cannot decide: a random state shows
several runs above the mean.

Bands. Once the verdict is known, bands are the runs of ``phi_s(y)`` above the half level
``(max phi_s + min phi_s) / 2`` (periodic; runs narrower than ``min_width`` dropped).
Runs give widths and gaps continuously in the configuration and are blind to the tilt;
a contact cluster can crack for an instant inside a band that is still there. As an
independent check the clusters of particles closer than ``cluster_gap`` (surface gap) that
wrap the cell along a1 = (Lx, 0) but not along a2 (tilted minimum image) are counted in
``n_clusters``. The geometry of the runs: ``width`` (mean, std over bands, units of a),
``gap`` (mean gap between consecutive bands), ``phi_in`` = area of disks in the bands /
area of the bands (the exact phi(y) averaged over the runs).

A second definition is reported beside it: the runs above the *mean* of the smoothed profile
(``count_mean``, ``width_mean``), as one would read "bands are where the density is above
average". The two differ by how far the smoothed edge's crossing moves with the level: for a
sharp band of width L_s in period P the half level crosses at the edge, the mean level
phi_gap + (phi_in - phi_gap) L_s / P crosses inside the band when L_s > P/2 and outside when
L_s < P/2. ``mode`` is the dominant index m* of S(k_y) (bands of period Ly/m*), and
``count_matches_mode`` says whether the half-level count equals it (a count that does not is a
defect of the measure, not a result).

Two more definitions take the count from S(k_y), N_s = m*, so they cannot disagree with the
dominant mode whatever the smoothing merges or splits: ``width_mode`` = (length of y where
phi_s is above its mean) / m*, and the study's conservation width ``width_conservation`` =
phi Ly / (phi_in_mode m*), from its relation phi L_box = phi_in N_s L_s (gaps counted empty),
with ``phi_in_mode`` the exact phi(y) averaged where phi_s is above its mean. On sharp bands of
extent L_s in empty gaps both equal L_s up to the smoothing's shift of the crossing.

In a small box the band period is quantized: N_s bands fit only with period Ly / N_s, so
widths and gaps are only meaningful up to that quantization (use Ly >> period).
"""

from __future__ import annotations

import math

import numpy as np

from .averaging import block_average
from .frames import Frame, as_frame, periodic_pairs


def area_fraction_profile(frame: Frame, nbins: int) -> tuple[np.ndarray, np.ndarray]:
    """(y (nbins,), phi(y) (nbins,)): the exact chord profile at bin centres (see module)."""
    ly, lx = frame.box.ly, frame.box.lx
    y = (np.arange(nbins) + 0.5) * ly / nbins
    phi = np.zeros(nbins)
    dy = ly / nbins
    for a in np.unique(frame.radius):
        yj = frame.y[frame.radius == a]
        k = int(math.ceil(a / dy)) + 1
        base = np.floor(yj / dy).astype(np.int64)
        for off in range(-k, k + 1):
            idx = base + off
            d = (idx + 0.5) * dy - yj
            np.add.at(phi, idx % nbins, 2.0 * np.sqrt(np.clip(a * a - d * d, 0.0, None)))
    return y, phi / lx


def gaussian_smooth(profile: np.ndarray, sigma_bins: float) -> np.ndarray:
    """Periodic convolution with a Gaussian of standard deviation ``sigma_bins`` bins (FFT)."""
    if sigma_bins <= 0:
        return profile.copy()
    q = 2 * np.pi * np.fft.rfftfreq(profile.size)
    return np.fft.irfft(np.fft.rfft(profile) * np.exp(-0.5 * (q * sigma_bins) ** 2), n=profile.size)


def structure_factor(frame: Frame, k: np.ndarray) -> np.ndarray:
    """S(k) = |sum_j exp(-i k . r_j)|^2 / N for wavevectors k (K,2); returns (K,)."""
    ph = np.asarray(k, dtype=np.float64).reshape(-1, 2) @ frame.pos.T
    return (np.cos(ph).sum(1) ** 2 + np.sin(ph).sum(1) ** 2) / frame.n


def long_wave_peak(frame: Frame, min_wavelength: float = 6.0, max_index: int = 12):
    """The strongest long-wave density mode in ANY direction: ``(S_max, k)`` over the
    reciprocal lattice vectors ``k = 2 pi h^-T m`` (|m_i| <= max_index) with wavelength
    ``2 pi / |k| >= min_wavelength`` (units of a; bands, not particle packing).

    Works in any periodic cell, Kraynik-Reinelt included, where the lab y axis is not a
    lattice direction and the y-profile of :class:`Stripes` has no meaning. A homogeneous
    state gives S_max of order 1 (a random one: the largest of a few dozen exponential
    variates, a few units); bands give S_max of order N, with ``k`` normal to the bands.
    """
    B = 2.0 * np.pi * frame.box.hinv.T
    m = np.arange(-max_index, max_index + 1)
    M = np.stack(np.meshgrid(m, m, indexing="ij"), axis=-1).reshape(-1, 2)
    M = M[np.any(M != 0, axis=1)]
    k = M @ B.T
    kk = np.hypot(k[:, 0], k[:, 1])
    k = k[(kk > 0) & (kk <= 2.0 * np.pi / min_wavelength)]
    if k.shape[0] == 0:
        return math.nan, np.zeros(2)
    sk = structure_factor(frame, k)
    i = int(np.argmax(sk))
    return float(sk[i]), k[i]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Periodic runs of True in ``mask``: (start, length) in bins."""
    n = mask.size
    if mask.all():
        return [(0, n)]
    if not mask.any():
        return []
    shift = int(np.argmin(mask))  # start scanning at a False bin
    m = np.roll(mask, -shift)
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    return [((s + shift) % n, e - s) for s, e in zip(starts, stops)]


def wrapping_clusters(frame: Frame, gap: float):
    """Clusters of particles with surface gap < ``gap`` and whether each wraps the cell.

    Returns ``labels`` (N,) and ``wraps`` (C,2) bool: whether cluster c contains a loop with
    a nonzero winding along a1 (column 0) or a2 (column 1), found by a breadth-first
    unwrapping along tilted-minimum-image bonds (a bond whose two unwrapped ends differ
    from its minimum-image vector by a lattice vector n1 a1 + n2 a2 closes a winding loop)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    n = frame.n
    i, j, rij, dist = periodic_pairs(frame.box, frame.pos, 2.0 * frame.radius.max() + gap)
    keep = dist - frame.radius[i] - frame.radius[j] < gap
    i, j, rij = i[keep], j[keep], rij[keep]
    g = coo_matrix((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    nc, labels = connected_components(g, directed=False)
    g = (g + g.T).tocsr()
    unwrapped = np.full((n, 2), np.nan)
    # bond vectors keyed by direction: r(i->j) = rij, r(j->i) = -rij
    vec = {}
    for a, b, r in zip(i.tolist(), j.tolist(), rij):
        vec[(a, b)], vec[(b, a)] = r, -r
    for c in range(nc):
        root = int(np.argmax(labels == c))
        order, pred = breadth_first_order(g, root, directed=False)
        unwrapped[root] = frame.pos[root]
        for v in order[1:]:
            unwrapped[v] = unwrapped[pred[v]] + vec[(int(pred[v]), int(v))]
    wraps = np.zeros((nc, 2), bool)
    if i.size:
        s = (unwrapped[j] - unwrapped[i] - rij) @ frame.box.hinv.T
        w = np.abs(np.rint(s)) > 0
        np.logical_or.at(wraps, labels[i], w)
    return labels, wraps


class Stripes:
    """Stripe detection and geometry of one frame (freud style: ``compute`` returns self).

    Parameters
    ----------
    bin_width : profile bin width in units of a (the bin count is round(Ly / bin_width))
    smoothing : Gaussian smoothing of the profile, standard deviation in units of a
    s_threshold, contrast_threshold : the verdict thresholds (module docstring)
    min_width : runs narrower than this (units of a) are not bands
    cluster_gap : surface gap below which two particles belong to one cluster (units of a)

    Results (after ``compute``): ``y``, ``profile`` (exact phi(y)), ``smoothed`` (nbins,);
    ``s_y``, ``s_x``, ``mode`` (m*), ``k_star``, ``contrast``, ``striped``; ``bands`` list of
    (y_start, width) in units of a; ``n_stripes``, ``width``, ``width_std``, ``gap``,
    ``phi_in`` (no bands and NaN geometry when not striped; ``runs`` keeps the raw runs);
    ``n_stripes_mean``, ``width_mean`` (runs above the mean level), ``count_matches_mode``;
    ``width_mode``, ``phi_in_mode``, ``width_conservation`` (N_s = m*; module docstring);
    ``in_band`` (N,) bool (centre inside a band); ``n_clusters``.

    Example
    -------
    >>> from activesusp import State
    >>> Stripes().compute(State.random(200, 0.5, seed=1)).striped
    False
    """

    def __init__(self, bin_width: float = 0.1, smoothing: float = 1.0, s_threshold: float = 10.0,
                 contrast_threshold: float = 0.3, min_width: float = 1.0, cluster_gap: float = 0.2):
        self.bin_width = float(bin_width)
        self.smoothing = float(smoothing)
        self.s_threshold = float(s_threshold)
        self.contrast_threshold = float(contrast_threshold)
        self.min_width = float(min_width)
        self.cluster_gap = float(cluster_gap)

    def compute(self, frame) -> "Stripes":
        f = as_frame(frame)
        box = f.box
        ly = box.ly
        nb = max(16, int(round(ly / self.bin_width)))
        dy = ly / nb
        self.y, self.profile = area_fraction_profile(f, nb)
        self.smoothed = gaussian_smooth(self.profile, self.smoothing / dy)
        # structure factor: dominant y mode and the x-like shell at the same |k|
        m_max = max(1, int(ly // 4.0))
        ky = 2 * np.pi * np.arange(1, m_max + 1) / ly
        sy = structure_factor(f, np.stack([np.zeros_like(ky), ky], 1))
        self.mode = int(np.argmax(sy)) + 1
        self.k_star = float(ky[self.mode - 1])
        self.s_y = float(sy[self.mode - 1])
        self.s_x = self._s_x(f)
        mean = float(self.smoothed.mean())
        self.contrast = float(self.smoothed.std() / mean) if mean > 0 else 0.0
        self.striped = bool(self.s_y >= self.s_threshold and self.s_y >= self.s_threshold * self.s_x
                            and self.contrast >= self.contrast_threshold)
        # bands: runs of the smoothed profile above its half level
        level = 0.5 * (self.smoothed.max() + self.smoothed.min())
        runs = [(s, L) for s, L in _runs(self.smoothed > level) if L * dy >= self.min_width]
        self.runs = [(s * dy, L * dy) for s, L in runs]
        if not self.striped:  # runs of a homogeneous profile are noise, not bands
            runs = []
        self.bands = [(s * dy, L * dy) for s, L in runs]
        widths = np.array([w for _, w in self.bands])
        self.n_stripes = len(self.bands)
        self.width = float(widths.mean()) if widths.size else math.nan
        self.width_std = float(widths.std()) if widths.size else math.nan
        self.gap = float((ly - widths.sum()) / widths.size) if widths.size else math.nan
        inside = np.zeros(nb, bool)
        for s, L in runs:
            inside[(s + np.arange(L)) % nb] = True
        self.phi_in = float(self.profile[inside].mean()) if inside.any() else math.nan
        # the second definition: runs of the smoothed profile above its mean (issue 16: the
        # width depends on the level; both are reported, docs/analysis.md)
        mean_runs = [(s, L) for s, L in _runs(self.smoothed > mean) if L * dy >= self.min_width] if self.striped else []
        wm = np.array([L * dy for _, L in mean_runs])
        self.n_stripes_mean = len(mean_runs)
        self.width_mean = float(wm.mean()) if wm.size else math.nan
        #: whether the band count agrees with the dominant mode of S(k_y) (a count that does
        #: not is a defect of the measure, not a result)
        self.count_matches_mode = bool(self.striped and self.n_stripes == self.mode)
        # the third and fourth definitions take the count from S(k_y), N_s = m*, so they cannot
        # disagree with it: the length above the mean shared among m* bands, and the study's
        # conservation width phi Ly = phi_in N_s L_s with phi_in the density above the mean
        above = self.smoothed > mean
        if self.striped and above.any():
            self.width_mode = float(above.sum() * dy / self.mode)
            self.phi_in_mode = float(self.profile[above].mean())
            self.width_conservation = float(self.profile.mean() * ly / (self.phi_in_mode * self.mode))
        else:
            self.width_mode = self.phi_in_mode = self.width_conservation = math.nan
        self.in_band = inside[np.minimum((f.y / dy).astype(np.int64), nb - 1)]
        self._edge_distance = self._distance_to_edges(f.y, runs, dy, ly)
        labels, wraps = wrapping_clusters(f, self.cluster_gap)
        self.n_clusters = int(np.sum(wraps[:, 0] & ~wraps[:, 1]))
        self.cluster_labels = labels
        return self

    def _s_x(self, f: Frame) -> float:
        """Mean S over reciprocal-lattice vectors near |k*| within 30 degrees of the x axis."""
        box = f.box
        b = 2 * np.pi * box.hinv.T  # columns: reciprocal vectors
        half_shell = np.pi / max(box.lx, box.ly)
        for widen in (1, 2, 4, 8):
            mmax = int(np.ceil((self.k_star + widen * half_shell) * max(box.lx, box.ly) / (2 * np.pi))) + 2
            m1, m2 = np.meshgrid(np.arange(0, mmax + 1), np.arange(-mmax, mmax + 1), indexing="ij")
            k = np.stack([m1.ravel(), m2.ravel()], 1) @ b.T
            kn = np.hypot(k[:, 0], k[:, 1])
            sel = ((np.abs(kn - self.k_star) <= widen * half_shell) & (k[:, 0] > 0)
                   & (np.abs(k[:, 1]) <= np.tan(np.pi / 6) * k[:, 0]))
            if sel.sum() >= 2:
                return float(structure_factor(f, k[sel]).mean())
        return math.nan

    @staticmethod
    def _distance_to_edges(y, runs, dy, ly):
        """(N,) distance from each centre to the nearest band edge (inf without bands)."""
        d = np.full(y.shape, np.inf)
        for s, L in runs:
            for e in (s * dy, (s + L) * dy):
                dd = np.abs(y - e) % ly
                d = np.minimum(d, np.minimum(dd, ly - dd))
        return d

    def edge_mask(self, depth: float = 2.0) -> np.ndarray:
        """(N,) bool: in a band with the centre within ``depth`` (units of a) of its edge."""
        return self.in_band & (self._edge_distance < depth)

    def summary(self) -> dict:
        return {"striped": self.striped, "count": self.n_stripes, "width": self.width,
                "width_std": self.width_std, "gap": self.gap, "phi_in": self.phi_in,
                "s_y": self.s_y, "s_x": self.s_x, "mode": self.mode, "contrast": self.contrast,
                "n_clusters": self.n_clusters, "count_mean": self.n_stripes_mean, "width_mean": self.width_mean,
                "count_matches_mode": self.count_matches_mode, "width_mode": self.width_mode,
                "phi_in_mode": self.phi_in_mode, "width_conservation": self.width_conservation}


SERIES_KEYS = ("strain", "striped", "count", "width", "gap", "phi_in", "s_y", "s_x", "contrast", "n_clusters",
               "mode", "count_mean", "width_mean", "count_matches_mode", "width_mode", "phi_in_mode",
               "width_conservation")


def stripe_series(frames, **params) -> dict[str, np.ndarray]:
    """Per-frame stripe measures: dict of (T,) arrays with keys :data:`SERIES_KEYS`."""
    st = Stripes(**params)
    rows = []
    for fr in frames:
        f = as_frame(fr)
        s = st.compute(f).summary()
        s["strain"] = f.strain
        rows.append(s)
    return {k: np.array([r[k] for r in rows], dtype=np.float64) for k in SERIES_KEYS}


def steady_stripes(series: dict, start: float | None = None) -> dict:
    """Block averages (mean, standard error: :func:`~activesusp.analysis.averaging.block_average`,
    the one the rheology uses) over the frames with strain >= ``start``
    (default: the second half of the run). ``striped`` is True when more than half of the
    window's frames are striped; width/gap/phi_in are averaged over the striped frames only
    (count over all, a frame that is not striped has none)."""
    strain = series["strain"]
    if start is None:
        start = 0.5 * strain.max() if strain.size else 0.0
    w = strain >= start - 1e-9
    striped_frac = float(series["striped"][w].mean()) if w.any() else 0.0
    sw = w & (series["striped"] > 0.5)
    out = {"striped": striped_frac > 0.5, "striped_fraction": striped_frac, "start": float(start),
           "frames": int(w.sum())}
    per_band = ("width", "gap", "phi_in", "mode", "count_mean", "width_mean", "count_matches_mode", "width_mode",
                "phi_in_mode", "width_conservation")
    for key in ("count", "s_y", "contrast") + per_band:
        if key not in series:  # a series written before the key existed
            out[key] = out[f"{key}_err"] = math.nan
            continue
        sel = sw if key in per_band else w
        m, e, _ = block_average(series[key][sel])
        out[key], out[f"{key}_err"] = m, e
    return out


def stripe_onset(series: dict, persist: float = 2.0, s_low: float = 2.0, s_high: float | None = None,
                 s_threshold: float = 10.0) -> dict:
    r"""When the bands appear and how fast they grow, from a :func:`stripe_series`.

    ``onset``: the first strain at which the striped verdict holds and keeps holding for the
    next ``persist`` units of strain (every frame in ``[onset, onset + persist]`` striped; a
    frame that flickers out of the verdict resets it); NaN if it never does (``onset_reached``
    False) -- then ``onset_lower_bound`` is the last strain of the run. ``first_striped``: the
    first striped frame at all.

    ``growth_rate``: the exponential growth rate sigma of the band signal,
    ``S(k*_y) ~ exp(sigma gamma)``, from a least-squares fit of ln S_y against strain over the
    growth window: from the last frame with ``S_y <= s_low`` (the noise of a homogeneous state,
    S ~ 1) before the signal first reaches ``s_high`` (default the verdict's ``s_threshold``),
    to that frame. ``growth_rate_err`` is the fit's standard error (residual scatter; the frames
    are correlated, so it is a lower bound: compare seeds for the real spread,
    :func:`over_seeds`). ``growth_window`` (start, end) and ``growth_frames``; NaN with fewer
    than 3 frames in the window.
    """
    strain = np.asarray(series["strain"], float)
    striped = np.asarray(series["striped"]) > 0.5
    s_y = np.asarray(series["s_y"], float)
    s_high = s_threshold if s_high is None else float(s_high)
    out = {"persist": float(persist), "onset": math.nan, "onset_reached": False,
           "onset_lower_bound": float(strain[-1]) if strain.size else math.nan,
           "first_striped": float(strain[striped][0]) if striped.any() else math.nan}
    for k in np.flatnonzero(striped):
        later = (strain >= strain[k]) & (strain <= strain[k] + persist + 1e-9)
        if strain[-1] >= strain[k] + persist - 1e-9 and striped[later].all():
            out["onset"], out["onset_reached"] = float(strain[k]), True
            break
    out.update(growth_rate=math.nan, growth_rate_err=math.nan, growth_window=(math.nan, math.nan),
               growth_frames=0)
    hi = np.flatnonzero(s_y >= s_high)
    if hi.size:
        end = int(hi[0])
        lows = np.flatnonzero(s_y[:end + 1] <= s_low)
        begin = int(lows[-1]) if lows.size else 0
        g, ls = strain[begin:end + 1], np.log(np.maximum(s_y[begin:end + 1], 1e-300))
        out["growth_window"], out["growth_frames"] = (float(g[0]), float(g[-1])), int(g.size)
        if g.size >= 3:
            A = np.stack([np.ones_like(g), g], axis=1)
            coef, *_ = np.linalg.lstsq(A, ls, rcond=None)
            resid = ls - A @ coef
            var = float(resid @ resid) / (g.size - 2)
            cov = var * np.linalg.inv(A.T @ A)
            out["growth_rate"], out["growth_rate_err"] = float(coef[1]), float(math.sqrt(cov[1, 1]))
    return out


def over_seeds(values) -> tuple[float, float, int]:
    """Mean, standard error of the mean (std with ddof 1 over sqrt(n); NaN for n < 2) and n of
    one measure over independent runs (seeds), ignoring NaN entries."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if v.size == 0:
        return math.nan, math.nan, 0
    err = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan
    return float(v.mean()), err, int(v.size)
