"""Build the study's report (issue 16) from the committed data alone: every figure of
docs/reproduction.md, its table of points, and a verdict per claim of the study (MODEL.md
section 8). It runs no simulation; what is not yet computed is reported as such, with the
command that computes it.

    python examples/study/report.py                 # docs/reproduction.md + docs/reproduction/figures/
    python examples/study/report.py --out /tmp/rep  # /tmp/rep/reproduction.md (CI builds it there)

Inputs, all under docs/reproduction/data/ (written by examples/study/run.py through
save_results.py, and by the protocol scripts): ``<stage>/<point>/summary.json`` (steady-state
rheology and stripe measures with errors), ``series.csv`` (stripe measures per frame),
``profiles.csv``, ``rheology.csv``, ``final.npz``; ``pair/pair.csv`` (the pair experiment);
``relax/<point>/`` (a thick stripe after the torque is weakened); ``strengthen/<point>/`` (a striped
state after the torque is raised); ``protocol/<point>/`` (the torque switched off or reversed);
``reverse/<point>/`` (runs at -gammadot, for lambda_odd/even).

Seeds. Points that differ only in the seed are combined: the mean over seeds, with the error
the larger of the standard error over seeds and the in-run block errors' root mean square over
sqrt(n); one seed keeps its in-run error. The widths computed from the band count (QUANTIZED)
carry the box's quantization error in quadrature with the in-run one (quantization_error). Where a point was also run longer (stage ``long``),
only the longest run counts.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from activesusp.analysis.averaging import half_trend

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
DATA = ROOT / "docs" / "reproduction" / "data"
sys.path.insert(0, str(HERE))

#: the width definitions of docs/analysis.md: summary key, label
WIDTHS = {"width_conservation": "conservation (the study's: phi L = phi_in N_s L_s, N_s = m*)",
          "width_mode": "mode (length above the mean / m*)",
          "width": "half level (runs above (max + min)/2)",
          "width_mean": "above the mean (runs)"}
#: a width may change by this fraction across the stripe window (mean over its second half against
#: the first) and the point still count as fully developed for that width's fit; S(k*_y) may go on
#: growing as the bands sharpen at a fixed width (its trend is reported, not used to select)
WIDTH_TREND_MAX = 0.1
#: the torque of the striped state the relax stage starts from (run.py: width_seed2 T~_A = 60)
SOURCE_TORQUE = 60.0
#: the protocol stages that change the torque of a striped state (run.py), and the torque of that
#: state: relax weakens phi 0.5, T~_A 60; strengthen raises phi 0.3, T~_A 60 (strain 300)
CHANGED = {"relax": SOURCE_TORQUE, "strengthen": 60.0}
#: the widths computed from the band count N_s = m* (an integer: the box holds whole bands)
QUANTIZED = ("width_conservation", "width_mode")


def quantization_error(width: float, m: float) -> float:
    """The standard error a periodic box adds to a width computed from its band count m: the box
    holds only whole bands, so a natural period lambda shows as L_y / m with m = L_y / lambda
    rounded, and the width (proportional to 1/m) is known to a relative +-1/(2m), a uniform
    error of standard deviation ``width / (m sqrt(12))`` (e.g. 1.5 a for 4.5 bands of 24 a).
    The in-run block error misses it (m* is constant over a steady window); seeds sample it
    only by chance."""
    return abs(width) / (m * math.sqrt(12.0))


STEADY_STAGES = ("width_fit", "width_more", "width_seed2", "width_seed3", "signs", "signs_more", "phase_06", "phase_07",
                 "long", "long_03", "long_03_seed2", "long_seed2", "signs_06", "threshold", "threshold_long", "threshold_low", "threshold_seed2", "threshold_long_05", "threshold_06", "threshold_06_long", "passive", "reverse",
                 "extension")


# ----------------------------------------------------------------------------------- data


@dataclass
class Point:
    stage: str
    name: str
    path: Path
    summary: dict
    torque: float
    phi: float
    seed: int
    n: int
    strain: float
    flow: str
    rate: float

    @property
    def stripes(self) -> dict:
        return self.summary.get("stripes") or {}

    def rheo(self, key):
        r = (self.summary.get("rheology") or {}).get(key) or {}
        return r.get("mean", math.nan), r.get("err", math.nan)

    def series(self) -> dict | None:
        return _read_csv(self.path / "series.csv")

    def width_trend(self, key) -> float:
        """Relative change of the width ``key`` across the stripe window: the mean over the
        striped frames of its second half over that of its first, minus 1 (NaN: no series)."""
        s = self.series()
        if s is None or key not in s:
            return math.nan
        start = self.stripes.get("window_start", 0.5 * self.strain)
        w = (s["strain"] >= start - 1e-9) & (s["striped"] > 0.5) & np.isfinite(s[key])
        return half_trend(s[key][w])

    def profiles(self) -> dict | None:
        return _read_csv(self.path / "profiles.csv")


def _read_csv(p: Path) -> dict | None:
    if not p.is_file():
        return None
    with open(p, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return None
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else math.nan for r in rows]) for k in rows[0]}


def band_count_history(striped) -> str:
    """What the striped runs' band counts did after the bands formed (a merge lowers the count
    for good): m* (the dominant mode of S(k_y), per frame) over the first and the last tenth of
    each run's striped frames (medians), and the smallest half-level gap in any striped frame."""
    n = 0
    changed = []
    low = (math.inf, None)
    for c in striped:
        for p in c.runs:
            s = p.series()
            if s is None or "mode" not in s or "gap" not in s:
                continue
            w = s["striped"] > 0.5
            if w.sum() < 10:
                continue
            m = s["mode"][w]
            k = max(1, len(m) // 10)
            first, last = float(np.median(m[:k])), float(np.median(m[-k:]))
            n += 1
            if first != last:
                changed.append(f"phi {p.phi:g}, T~_A {p.torque:g}, seed {p.seed}: {first:g} -> {last:g}")
            g = s["gap"][w]
            if np.isfinite(g).any() and float(np.nanmin(g)) < low[0]:
                low = (float(np.nanmin(g)), p)
    if not n:
        return ""
    out = (f"; once the bands formed, the band count m* (which a merge lowers for good) is the same over the last "
           f"tenth of the striped frames as over the first in {n - len(changed)} of {n} striped runs"
           + (f" (changed: {'; '.join(changed)})" if changed else ""))
    if low[1] is not None:
        p = low[1]
        out += (f"; the smallest gap in any striped frame is {_fmt(low[0])} a (phi {p.phi:g}, T~_A {p.torque:g}, "
                f"seed {p.seed}, stage {p.stage})")
    return out


def load_points(data: Path, stages=STEADY_STAGES) -> list[Point]:
    out = []
    for stage in stages:
        for s in sorted((data / stage).glob("*/summary.json")):
            summ = json.loads(s.read_text())
            if summ.get("status") != "completed":
                continue
            sc = summ.get("scene") or {}
            torque = ((sc.get("interactions") or {}).get("active_torque") or {}).get("torque", 0.0)
            flow = sc.get("flow") or {}
            out.append(Point(stage, s.parent.name, s.parent, summ, float(torque), float(summ.get("phi")),
                             int(summ.get("seed", 0)), int(summ.get("n", 0)), float(summ.get("strain", 0.0)),
                             flow.get("kind", "simple_shear"), float(flow.get("rate", 1.0))))
    return out


@dataclass
class Combined:
    """The seeds of one (phi, T~_A, flow, rate) point."""
    phi: float
    torque: float
    flow: str
    rate: float
    runs: list = field(default_factory=list)

    @property
    def seeds(self):
        return sorted(p.seed for p in self.runs)

    @property
    def n(self):
        return self.runs[0].n

    @property
    def strain(self):
        return min(p.strain for p in self.runs)

    def trend(self):
        """The largest growth of S(k*_y) across the stripe window over the seeds (NaN: not saved)."""
        t = [p.stripes.get("s_y_trend") for p in self.runs]
        t = [x for x in t if x is not None and math.isfinite(x)]
        return max(t) if t else math.nan

    def width_trend(self, key="width_conservation"):
        """The largest |relative change| of the width ``key`` across the window over the seeds."""
        t = [p.width_trend(key) for p in self.runs]
        t = [x for x in t if math.isfinite(x)]
        return max(t, key=abs) if t else math.nan

    def developed(self, key="width_conservation"):
        """Fully developed for the width ``key``: it changes by at most WIDTH_TREND_MAX across the
        window in every seed whose series was saved (points without one count as developed)."""
        t = self.width_trend(key)
        return not (math.isfinite(t) and abs(t) > WIDTH_TREND_MAX)

    def striped_votes(self):
        return [bool(p.stripes.get("striped")) for p in self.runs]

    @property
    def striped(self):
        v = self.striped_votes()
        return sum(v) > len(v) / 2

    def value(self, get) -> tuple[float, float, int]:
        """Seed combination of ``get(point) -> (value, err)`` (module docstring)."""
        vals = [get(p) for p in self.runs]
        vals = [(v, e) for v, e in vals if v is not None and math.isfinite(v)]
        if not vals:
            return math.nan, math.nan, 0
        v = np.array([a for a, _ in vals])
        e = np.array([b if b is not None and math.isfinite(b) else 0.0 for _, b in vals])
        if v.size == 1:
            return float(v[0]), float(e[0]), 1
        sem = float(v.std(ddof=1) / math.sqrt(v.size))
        return float(v.mean()), max(sem, float(np.sqrt(np.mean(e ** 2)) / math.sqrt(v.size))), int(v.size)

    def stripe(self, key, striped_only=True):
        def get(p):
            if striped_only and not p.stripes.get("striped"):
                return None, None
            v, e = p.stripes.get(key), p.stripes.get(f"{key}_err")
            m = p.stripes.get("mode")
            if key in QUANTIZED and v is not None and m and math.isfinite(v) and math.isfinite(m) and m > 0:
                e = math.hypot(e if e is not None and math.isfinite(e) else 0.0, quantization_error(v, m))
            return v, e
        return self.value(get)

    def rheo(self, key):
        return self.value(lambda p: p.rheo(key))

    def z(self):
        return self.value(lambda p: (p.summary.get("Z"), p.summary.get("Z_err")))


def combine(points: list[Point]) -> list[Combined]:
    longest = {}
    for p in points:
        k = (p.phi, p.torque, p.flow, p.rate, p.seed)
        if k not in longest or p.strain > longest[k].strain:
            longest[k] = p
    groups: dict = {}
    for (phi, t, flow, rate, _), p in longest.items():
        groups.setdefault((phi, t, flow, rate), Combined(phi, t, flow, rate)).runs.append(p)
    return sorted(groups.values(), key=lambda c: (c.flow, c.rate, c.phi, c.torque))


# ----------------------------------------------------------------------------------- theory


def theory_alpha(delta: float = 1e-3) -> dict:
    """alpha of MODEL.md section 8, ``alpha = 2 a R^FOmega_L / (R^TOmega_L - 8 pi eta0 a^3)``,
    from this code's pair resistance functions (the leading terms of Jeffrey & Onishi 1984 /
    Jeffrey 1992, ``activesusp._kernels.lubrication.coefficients``) for two equal spheres at
    contact, where the regularized log factor is ln(1/delta): R^FOmega_L = be_i (the force on a
    sphere per unit spin of itself, (1/6) ln(1/delta) in units 6 pi eta0 a^2), R^TOmega_L = c_ii
    ((4/15) ln(1/delta), units 6 pi eta0 a^3); 8 pi eta0 a^3 = 4/3 in those units. Also the value
    with the Stokes term added rather than subtracted (the total rotational resistance), since the
    formula's sign is the reading a reader must check."""
    from activesusp._kernels.lubrication import coefficients

    g_log = math.log(1.0 / delta)
    c = coefficients(1.0, 1.0, 1.0 / delta, g_log)
    be, c_ii = c[2], c[4]
    stokes = 4.0 / 3.0
    return {"delta": delta, "R_FO": be, "R_TO": c_ii, "alpha": 2.0 * be / (c_ii - stokes),
            "alpha_plus": 2.0 * be / (c_ii + stokes)}


def theory_width(alpha: float, torque):
    return alpha * np.asarray(torque, float) + 2.0 * (1.0 - alpha / 3.0)


# ----------------------------------------------------------------------------------- figures


def _fig(w=6.0, h=4.0, ncols=1, nrows=1, **kw):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False, **kw)


def _save(fig, out: Path, name: str) -> str:
    p = out / "reproduction" / "figures" / f"{name}.png"
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(p)
    return f"reproduction/figures/{name}.png"


def _phis(comb):
    return sorted({c.phi for c in comb})


def _shear(comb):
    return [c for c in comb if c.flow == "simple_shear" and c.rate > 0]


def fit_points(comb, key, phi_range=(0.3, 0.5)):
    """The points a width fit takes: simple shear at +gammadot, T~_A > 0, phi in ``phi_range``,
    striped, fully developed for ``key`` (:meth:`Combined.developed`) and with a finite width."""
    return [c for c in _shear(comb)
            if phi_range[0] - 1e-9 <= c.phi <= phi_range[1] + 1e-9 and c.torque > 0 and c.striped and c.developed(key)
            and math.isfinite(c.stripe(key)[0])]


def _weighted_fit(A, y, e):
    """Weighted least squares y ~ A p (A (n, k)) with the errors ``e``, as plot.figures.linear_fit
    computes it (weights 1/e^2); errors that are missing or zero take the largest finite one.
    The errors are the seed-combined ones (with the box's quantization for the m*-based widths,
    quantization_error); where they still underestimate the scatter between points, the
    covariance is scaled by the reduced chi^2 when it exceeds 1."""
    e = np.where(np.isfinite(e) & (e > 0), e, np.nanmax(e[np.isfinite(e)]) if np.isfinite(e).any() else 1.0)
    wt = 1.0 / np.maximum(e, 1e-12) ** 2
    cov = np.linalg.inv(A.T @ (A * wt[:, None]))
    p = cov @ A.T @ (wt * y)
    chi2 = float(np.sum(((y - A @ p) / e) ** 2) / max(len(y) - A.shape[1], 1))
    cov = cov * max(chi2, 1.0)
    return {"p": p, "err": np.sqrt(np.diag(cov)), "cov": cov, "chi2": chi2, "n": len(y)}


def fit_width(comb, key, phi_range=(0.3, 0.5)):
    """Weighted linear fit L_s = p0 T~_A + p1 over the striped points with 0.3 <= phi <= 0.5."""
    rows = [(c.torque, *c.stripe(key)[:2]) for c in fit_points(comb, key, phi_range)]
    if len(rows) < 3 or len({r[0] for r in rows}) < 2:
        return None
    t, w, e = (np.array(x, float) for x in zip(*rows))
    return _weighted_fit(np.stack([t, np.ones_like(t)], 1), w, e)


def fit_width_phi(comb, key, phi_range=(0.3, 0.5), phi0=0.4):
    """The nested test of "the width does not depend on phi": the weighted fit of
    L_s = p0 T~_A + p1 + c (phi - phi0) over the same points as :func:`fit_width`, with the
    covariance scaled by the reduced chi^2 where it exceeds 1. ``c`` (a per unit phi) beyond
    3 sigma says the width depends on phi at equal torque; within 2 sigma it does not show.
    None: fewer than four points or a single phi."""
    rows = [(c.torque, c.phi, *c.stripe(key)[:2]) for c in fit_points(comb, key, phi_range)]
    if len(rows) < 4 or len({r[1] for r in rows}) < 2 or len({r[0] for r in rows}) < 2:
        return None
    t, phi, w, e = (np.array(x, float) for x in zip(*rows))
    return _weighted_fit(np.stack([t, np.ones_like(t), phi - phi0], 1), w, e)


def figure_width(comb, out, alpha):
    fig, axs = _fig(11, 7.5, 2, 2, sharex=True)
    fits = {}
    for ax, (key, label) in zip(axs.ravel(), WIDTHS.items()):
        for k, phi in enumerate(_phis(_shear(comb))):
            rows = [(c.torque, *c.stripe(key)[:2], c.striped, len(c.runs)) for c in _shear(comb)
                    if c.phi == phi and c.torque > 0]
            rows = [r for r in rows if r[3] and math.isfinite(r[1])]
            still = {c.torque for c in _shear(comb) if c.phi == phi and not c.developed(key)}
            if rows:
                t, w, e, _, ns = zip(*rows)
                steady = [i for i, x in enumerate(t) if x not in still]
                grow = [i for i, x in enumerate(t) if x in still]
                ax.errorbar([t[i] for i in steady], [w[i] for i in steady], yerr=[e[i] for i in steady],
                            fmt="os^vD"[k % 5], color=f"C{k}", capsize=2, label=rf"$\phi = {phi:g}$")
                if grow:
                    ax.errorbar([t[i] for i in grow], [w[i] for i in grow], yerr=[e[i] for i in grow], fmt="os^vD"[k % 5],
                                color=f"C{k}", mfc="none", capsize=2, label=rf"$\phi = {phi:g}$, width still changing (not fitted)")
        f = fit_width(comb, key)
        fits[key] = f
        tt = np.linspace(0, 115, 50)
        if f is not None:
            ax.plot(tt, f["p"][0] * tt + f["p"][1], "k-", lw=1,
                    label=rf"fit $0.3\leq\phi\leq0.5$: ${f['p'][0]:.3f}(\pm{f['err'][0]:.3f})\,\tilde T_A + {f['p'][1]:.2f}(\pm{f['err'][1]:.2f})$")
        ax.plot(tt, theory_width(alpha["alpha_plus"], tt), "k:", lw=1,
                label=rf"theory, $\alpha = {alpha['alpha_plus']:.2f}$ (Stokes term added)")
        ax.set_ylim(0, 45)
        ax.set_title(label, fontsize=9)
        ax.set_ylabel(r"$L_s/a$")
        ax.legend(frameon=False, fontsize=7)
    for ax in axs[-1]:
        ax.set_xlabel(r"$\tilde T_A$")
    return _save(fig, out, "width_vs_torque"), fits


def figure_phase(comb, out, fit, phi_in_measured, gap_measured, raised=()):
    """The phase diagram; ``raised``: the strengthen stage's points (:func:`ended`), drawn as
    stars inside the random start's circle (filled: the raised striped state kept its bands)."""
    fig, axs = _fig(9.0, 4.5)
    ax = axs[0, 0]
    pts = [c for c in _shear(comb) if c.torque >= 0]
    for c in pts:
        votes = c.striped_votes()
        mixed = 0 < sum(votes) < len(votes)
        ax.scatter(c.torque, c.phi, s=60, marker="o", facecolors=("C3" if c.striped else "none"),
                   edgecolors=("C1" if mixed else ("C3" if c.striped else "k")), lw=1.5)
    for r in raised:
        ax.scatter(r["torque"], r["phi"], s=30, marker="*", facecolors=("C3" if r["striped"] else "none"),
                   edgecolors="C3" if r["striped"] else "k", lw=0.8)
    ax.scatter([], [], c="C3", label="striped (S(k_y) verdict, window majority)")
    ax.scatter([], [], facecolors="none", edgecolors="k", label="not striped")
    if raised:
        ax.scatter([], [], s=30, marker="*", c="C3", label="a striped state raised to this torque kept its bands")
    if fit is not None:
        labels = [rf"measured $\phi_{{in}}={phi_in_measured:.2f}$, $L_g={gap_measured:.1f}a$"] + [
            rf"$\phi_{{in}}={pin}$, $L_g = 2a$" for pin in ASSUMED_PHI_IN]
        for (pin, lg), ls, lab in zip(boundary_styles(phi_in_measured, gap_measured), ("C0-", "C2--", "C4-.", "C5:"),
                                      labels):
            if not (math.isfinite(pin) and math.isfinite(lg)):
                continue
            ph = np.linspace(0.2, min(pin - 1e-3, 0.8), 200)
            tb = _boundary(fit, ph, pin, lg)
            ok = (tb > -20) & (tb < 200)
            ax.plot(tb[ok], ph[ok], ls, lw=1, label=lab)
    ax.set_xlim(-5, 130)
    ax.set_ylim(0.25, 0.75)
    ax.set_xlabel(r"$\tilde T_A$")
    ax.set_ylabel(r"$\phi$")
    ax.set_title(r"boundary $L_s(\tilde T_A) = \phi L_g / (\phi_{in} - \phi)$ with the fitted $L_s$", fontsize=9)
    ax.legend(frameon=False, fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return _save(fig, out, "phase_diagram")


#: the in-band area fractions the study's appendix assumes for its boundaries (with L_g = 2 a)
ASSUMED_PHI_IN = (0.7, 0.8, 0.9)


def boundary_styles(phi_in, gap):
    """(phi_in, L_g) of the boundaries drawn and tabulated: the measured ones, then the appendix's."""
    return [(phi_in, gap)] + [(pin, 2.0) for pin in ASSUMED_PHI_IN]


def _boundary(fit, phi, phi_in, gap):
    """The fitted L_s(T~_A) = p0 T~_A + p1 equal to phi L_g / (phi_in - phi), solved for T~_A
    (``phi`` a number or an array below phi_in)."""
    p0, p1 = fit["p"]
    return (phi * gap / (phi_in - phi) - p1) / p0


def boundary_torque(fit, phi, phi_in, gap):
    """The torque on the conservation boundary at ``phi`` (nan where phi >= phi_in: no band can
    hold the particles)."""
    if fit is None or not (math.isfinite(phi_in) and math.isfinite(gap)) or phi >= phi_in:
        return math.nan
    return _boundary(fit, phi, phi_in, gap)


def boundary_table(comb, fit, phi_in, gap) -> list[str]:
    """The boundary's torque per phi (measured phi_in and L_g, and the appendix's assumed ones),
    the observed weakest striped and strongest unstriped positive torques, and how many points
    lie on the side the measured boundary predicts (striped above it)."""
    if fit is None:
        return []
    labels = [f"measured phi_in {phi_in:.2f}, L_g {gap:.1f} a"] + [f"phi_in {pin}, L_g 2 a" for pin in ASSUMED_PHI_IN]
    styles = [(pin, lg, lab) for (pin, lg), lab in zip(boundary_styles(phi_in, gap), labels)]
    pos = [c for c in _shear(comb) if c.torque > 0]
    lines = ["| phi | " + " | ".join(f"T~_A on the boundary ({lab})" for _, _, lab in styles)
             + " | weakest striped T~_A run | strongest unstriped T~_A run |",
             "|---" * (len(styles) + 3) + "|"]
    agree, total = [0] * len(styles), [0] * len(styles)
    for phi in _phis(pos):
        at = [c for c in pos if c.phi == phi]
        tb = [boundary_torque(fit, phi, pin, lg) for pin, lg, _ in styles]
        st = [c.torque for c in at if c.striped]
        un = [c.torque for c in at if not c.striped]
        cells = [f"{phi:g}"] + ["-" if not math.isfinite(t) else f"{t:.0f}" for t in tb]
        cells += [f"{min(st):g}" if st else "-", f"{max(un):g}" if un else "-"]
        lines.append("| " + " | ".join(cells) + " |")
        for c in at:
            for k, t in enumerate(tb):
                if math.isfinite(t):
                    total[k] += 1
                    agree[k] += int((c.torque >= t) == c.striped)
    if any(total):
        lines += ["", "Positive-torque points on the side each boundary predicts (striped above it): "
                  + "; ".join(f"{lab}: {a} of {n}" for (_, _, lab), a, n in zip(styles, agree, total) if n)
                  + ". The boundary is the study's appendix's necessary condition (a band must hold the particles "
                    "it gathers): points striped below it mean that the fitted width, phi_in or gap do not describe "
                    "those bands; points unstriped above it, that the condition is not sufficient (or that their "
                    "bands had not formed by the end of the run)."]
    return lines


def figure_vs_torque(comb, out, name, panels):
    """One panel per (getter, label); a line per phi; both signs of the torque."""
    fig, axs = _fig(5.0 * len(panels), 3.8, len(panels), 1)
    for ax, (get, label) in zip(axs[0], panels):
        for k, phi in enumerate(_phis(_shear(comb))):
            rows = [(c.torque, *get(c)[:2]) for c in _shear(comb) if c.phi == phi]
            rows = sorted(r for r in rows if math.isfinite(r[1]))
            if rows:
                t, v, e = zip(*rows)
                ax.errorbar(t, v, yerr=e, fmt="o-", ms=4, color=f"C{k}", capsize=2, label=rf"$\phi={phi:g}$")
        ax.axvline(0, color="0.8", lw=0.8)
        ax.set_xlabel(r"$\tilde T_A$")
        ax.set_ylabel(label)
        ax.legend(frameon=False, fontsize=7)
    return _save(fig, out, name)


def figure_stationarity(points, out):
    """S(k*_y) and the mode width against strain for every point with a stripe series: a row of
    two panels per phi, one line per (T~_A, seed), the stripe window's start dotted."""
    with_series = [(p, p.series()) for p in points if p.flow == "simple_shear"]
    with_series = [(p, s) for p, s in with_series if s is not None]
    if not with_series:
        return None
    phis = sorted({p.phi for p, _ in with_series})
    fig, axs = _fig(11, 2.6 * len(phis) + 0.6, 2, len(phis), sharex=True)
    for row, phi in enumerate(phis):
        a_s, a_w = axs[row]
        sub = sorted([(p, s) for p, s in with_series if p.phi == phi], key=lambda r: (r[0].rate, r[0].torque, r[0].seed))
        for k, (p, s) in enumerate(sub):
            lab = rf"$\tilde T_A={p.torque:g}$, seed {p.seed}" + ("" if p.rate > 0 else r", $-\dot\gamma$")
            a_s.semilogy(s["strain"], np.maximum(s["s_y"], 1e-2), "-", lw=0.8, color=f"C{k % 10}", label=lab)
            key = "width_mode" if "width_mode" in s else "width"
            a_w.plot(s["strain"], s[key], "-", lw=0.8, color=f"C{k % 10}")
            w0 = p.stripes.get("window_start")
            if w0 is not None:
                a_s.axvline(w0, color=f"C{k % 10}", ls=":", lw=0.6)
                a_w.axvline(w0, color=f"C{k % 10}", ls=":", lw=0.6)
        a_s.axhline(10, color="k", lw=0.6, ls="--")
        a_s.set_ylabel(rf"$S(k^*_y)$, $\phi={phi:g}$")
        a_w.set_ylabel(r"mode width $L_s/a$")
        a_s.legend(frameon=False, fontsize=6, ncol=2)
    for ax in axs[-1]:
        ax.set_xlabel(r"strain $\dot\gamma t$ (dotted: the stripe window's start; dashed: the verdict's threshold)")
    return _save(fig, out, "stationarity")


def figure_profiles(comb, out, phi=0.5):
    rows = [(c, c.runs[0].profiles()) for c in _shear(comb) if c.phi == phi]
    rows = [(c, p) for c, p in rows if p is not None]
    if not rows:
        return None
    fig, axs = _fig(11, 6.5, 2, 2, sharex=True)
    for k, (c, p) in enumerate(sorted(rows, key=lambda r: r[0].torque)):
        lab = rf"$\tilde T_A={c.torque:g}$ (seed {c.runs[0].seed})"
        axs[0, 0].plot(p["y"], p["ux_lab"] - p["y"] * c.rate, color=f"C{k}", lw=0.9, label=lab)
        if not c.striped:  # aligning a homogeneous state on its noisiest mode draws a band that is not there
            continue
        axs[0, 1].plot(p["y"], p["ux"] - p["y"] * c.rate, color=f"C{k}", lw=0.9, label=lab)
        axs[1, 0].plot(p["y"], p["phi"], color=f"C{k}", lw=0.9)
        axs[1, 1].plot(p["y"], p["omega_rel"], color=f"C{k}", lw=0.9)
    axs[0, 0].set_title(r"lab frame: $\langle U_x\rangle - \dot\gamma y$", fontsize=9)
    axs[0, 1].set_title(r"stripe frame (aligned on $m^*$; striped points only): $\langle U_x\rangle - \dot\gamma y$",
                        fontsize=9)
    axs[1, 0].set_ylabel(r"$\phi(y)$ (stripe frame)")
    axs[1, 1].set_ylabel(r"$\langle\Omega_z\rangle/\Omega_0$ (stripe frame)")
    for ax in axs[1]:
        ax.set_xlabel(r"$y/a$")
    axs[0, 0].legend(frameon=False, fontsize=7)
    return _save(fig, out, "profiles_phi05")


def _draw_final(ax, path: Path, title: str):
    from matplotlib.collections import EllipseCollection

    z = np.load(path)
    lx, ly = float(z["box"][0]), float(z["box"][1])
    pos, r = z["pos"].astype(float), z["radius"].astype(float)
    pos[:, 0] %= lx
    pos[:, 1] %= ly
    w0 = float(z["omega0"])
    col = z["omega"] / w0 if math.isfinite(w0) and w0 != 0 else z["omega"]
    ec = EllipseCollection(2 * r, 2 * r, np.zeros_like(r), units="xy", offsets=pos, offset_transform=ax.transData,
                           cmap="RdBu_r", clim=(-1, 3))
    ec.set_array(col)
    ax.add_collection(ec)
    ax.set_xlim(0, lx)
    ax.set_ylim(0, ly)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)
    return ec


def figure_snapshots(points, out, data):
    picks = []
    for phi in (0.6, 0.5):
        for t in (60, 20, 0, -20, -60):
            for p in points:
                if p.phi == phi and p.torque == t and p.rate > 0 and (p.path / "final.npz").is_file():
                    picks.append((p.path / "final.npz", rf"$\phi={phi:g}$, $\tilde T_A={t:g}$, strain {p.strain:g}"))
                    break
    for d in sorted((data / "protocol").glob("*/final.npz")):
        picks.append((d, f"protocol {d.parent.name}"))
    if not picks:
        return None
    picks = picks[:8]
    ncol = min(4, len(picks))
    nrow = (len(picks) + ncol - 1) // ncol
    fig, axs = _fig(3.2 * ncol, 3.4 * nrow, ncol, nrow)
    ec = None
    for ax in axs.ravel()[len(picks):]:
        ax.set_axis_off()
    for ax, (p, title) in zip(axs.ravel(), picks):
        ec = _draw_final(ax, p, title)
    if ec is not None:
        fig.colorbar(ec, ax=axs.ravel().tolist(), shrink=0.6,
                     label=r"$\Omega_z/\Omega_0$ ($\Omega_z/\dot\gamma$ at $\tilde T_A = 0$)")
    return _save(fig, out, "snapshots")


def figure_pair(data, out):
    p = _read_csv(data / "pair" / "pair.csv")
    if p is None:
        return None
    from matplotlib.patches import Circle

    fig, axs = _fig(7, 4)
    ax = axs[0, 0]
    for k, t in enumerate(sorted(set(p["torque"]))):
        m = p["torque"] == t
        ax.plot(p["dx"][m], p["dy"][m], color=f"C{k}", lw=1, label=rf"$\tilde T_A={t:g}$")
    ax.add_patch(Circle((0, 0), 2.0, fill=False, ls=":", color="k"))
    ax.set_aspect("equal")
    ax.set_xlim(-8, 8)
    ax.set_xlabel(r"$(x_A-x_B)/a$")
    ax.set_ylabel(r"$(y_A-y_B)/a$")
    ax.legend(frameon=False, fontsize=7, ncol=2)
    return _save(fig, out, "pair")


def figure_relax(data, out):
    """S(k*_y) and the conservation width after the torque of a striped state is suddenly
    changed (stages relax: weakened; strengthen: raised; CHANGED), against the strain since
    the switch."""
    runs = [(stage, d, _read_csv(d / "series.csv"), json.loads((d / "summary.json").read_text()))
            for stage in CHANGED for d in sorted((data / stage).glob("*")) if (d / "series.csv").is_file()]
    if not runs:
        return None
    fig, axs = _fig(10, 4, 2, 1)
    for k, (stage, d, s, summ) in enumerate(runs):
        t_to = (((summ.get("scene") or {}).get("interactions") or {}).get("active_torque") or {}).get("torque")
        lab = rf"$\phi$ {summ.get('phi'):g}: $\tilde T_A$ {CHANGED[stage]:g} $\to$ {t_to:g}"
        x = s["strain"] - s["strain"][0]
        style = "o-" if stage == "relax" else "s--"
        axs[0, 0].semilogy(x, np.maximum(s["s_y"], 1e-2), style, ms=2, lw=0.8, color=f"C{k}", label=lab)
        key = "width_conservation" if "width_conservation" in s else "width"
        axs[0, 1].plot(x, s[key], style, ms=2, lw=0.8, color=f"C{k}", label=lab)
    axs[0, 0].axhline(10, color="k", lw=0.6, ls="--")
    axs[0, 0].set_ylabel(r"$S(k^*_y)$")
    axs[0, 1].set_ylabel(r"conservation width $L_s/a$ (striped frames)")
    for ax in axs[0]:
        ax.set_xlabel("strain after the switch")
    axs[0, 0].legend(frameon=False, fontsize=7)
    return _save(fig, out, "relaxation")


def odd_even_rows(comb):
    """lambda_odd = (Psi_1(+) - Psi_1(-))/4, lambda_even = (Psi_1(+) + Psi_1(-))/4 (MODEL.md
    section 6): Psi_1 at +gammadot and at -gammadot *with the same T_A*, against
    Gamma~ = gammadot / (|T_A| / 6 pi eta0 a^3) = 1 / |T~_A|.

    The scene's torque is relative, T~_A = T_A / (6 pi eta0 a^3 gammadot), so the same T_A at
    -gammadot is the relative torque -T~_A there; the mirror y -> -y maps (gammadot, T_A) onto
    (-gammadot, -T_A) and leaves N1 unchanged, so Psi_1(-gammadot, T_A) = Psi_1(+gammadot, -T_A):
    where no run at -gammadot exists the point at +gammadot and -T~_A stands for it (the stage
    ``reverse`` checks the mirror: mirror_rows). Rows: (phi, T~_A, Gamma~, lambda_odd, err,
    lambda_even, err, source of Psi_1(-))."""
    rows = []
    for c in comb:
        if c.flow != "simple_shear" or c.rate <= 0 or c.torque == 0:
            continue
        partner, how = None, ""
        for d in comb:
            if d.flow == c.flow and d.phi == c.phi and d.rate < 0 and d.torque == -c.torque:
                partner, how = d, "run at -gammadot"
        if partner is None:
            for d in comb:
                if d.flow == c.flow and d.phi == c.phi and d.rate > 0 and d.torque == -c.torque:
                    partner, how = d, "mirror of +gammadot, -T~_A"
        if partner is None:
            continue
        (pp, pe, _), (pm, me, _) = c.rheo("Psi1"), partner.rheo("Psi1")
        err = 0.25 * math.hypot(pe, me)
        rows.append((c.phi, c.torque, 1.0 / abs(c.torque), (pp - pm) / 4, err, (pp + pm) / 4, err, how))
    return rows


def mirror_rows(comb):
    """The mirror check: a run at -gammadot with the relative torque T~_A is the mirror image of
    the run at +gammadot with T~_A (the same physics): eta, Psi_1, eta_rot and the stripe verdict
    must agree within errors. Rows: (phi, T~_A, key, value at +, err, value at -, err)."""
    out = []
    for d in comb:
        if d.flow != "simple_shear" or d.rate >= 0:
            continue
        for c in comb:
            if c.flow == d.flow and c.phi == d.phi and c.rate > 0 and c.torque == d.torque:
                for key in ("eta", "Psi1", "eta_rot"):
                    out.append((c.phi, c.torque, key, *c.rheo(key)[:2], *d.rheo(key)[:2]))
                out.append((c.phi, c.torque, "striped", float(c.striped), 0.0, float(d.striped), 0.0))
    return out


def figure_odd_even(comb, out):
    rows = odd_even_rows(comb)
    if not rows:
        return None
    fig, axs = _fig(6.5, 4)
    ax = axs[0, 0]
    k = 0
    for phi in sorted({r[0] for r in rows}):
        for sign, mk in ((1, "o"), (-1, "v")):
            sub = sorted((r for r in rows if r[0] == phi and np.sign(r[1]) == sign), key=lambda r: r[2])
            if not sub:
                continue
            g = [r[2] for r in sub]
            lab = rf"$\phi={phi:g}$, $T_A {'>' if sign > 0 else '<'} 0$"
            ax.errorbar(g, [r[3] for r in sub], yerr=[r[4] for r in sub], fmt=mk + "-", color=f"C{k}", capsize=2,
                        label=r"$\lambda_{odd}$, " + lab)
            ax.errorbar(g, [r[5] for r in sub], yerr=[r[6] for r in sub], fmt=mk + "--", color=f"C{k}", capsize=2,
                        mfc="none", label=r"$\lambda_{even}$, " + lab)
            k += 1
    ax.axhline(0, color="0.8", lw=0.8)
    ax.set_xlabel(r"$\tilde\Gamma = \dot\gamma / (|T_A| / 6\pi\eta_0 a^3) = 1/|\tilde T_A|$")
    ax.set_ylabel(r"$\lambda / \eta_0$")
    ax.legend(frameon=False, fontsize=7)
    return _save(fig, out, "odd_even")


# ----------------------------------------------------------------------------------- verdicts

CONFIRMED, REFUTED, UNDECIDED = "confirmed", "refuted", "cannot yet decide"


def _fmt(v, e=None, nd=3):
    if v is None or not math.isfinite(v):
        return "-"
    s = f"{v:.{nd}g}"
    return s if e is None or not math.isfinite(e) else f"{s} +- {e:.2g}"


def _seed_verdicts(c) -> str:
    """The strain of each seed of ``c`` and, where the seeds disagree, which was striped."""
    if len({p.strain for p in c.runs}) == 1 and len(set(c.striped_votes())) == 1:
        return f"strain {c.runs[0].strain:g}"
    if len(set(c.striped_votes())) == 1:
        return "strain " + ", ".join(f"{p.strain:g}" for p in sorted(c.runs, key=lambda p: p.seed))
    return "seeds disagree: " + ", ".join(
        f"seed {p.seed} {'striped' if p.stripes.get('striped') else 'not'} at strain {p.strain:g}"
        for p in sorted(c.runs, key=lambda p: p.seed))


def _onsets(cs) -> str:
    """The strain by which each striped (phi, T~_A) of ``cs`` formed its bands (the earliest
    onset among its runs), e.g. "65 (T~_A 20), 118 (T~_A 40)"; "" when none was recorded."""
    got = []
    for c in sorted(cs, key=lambda c: c.torque):
        on = [p.stripes.get("onset") for p in c.runs if p.stripes.get("onset_reached") and p.stripes.get("onset")]
        if on:
            got.append(f"{min(on):.0f} (T~_A {c.torque:g})")
    return ", ".join(got)


def ended(data: Path, stage: str) -> list[dict]:
    """The saved points of a protocol stage: phi, the torque switched to, the stripe verdict of
    the run's window, S(k*_y) at the switch and at the end (nan without a series), the strain
    run since the switch."""
    out = []
    for p in sorted((data / stage).glob("*/summary.json")):
        sm = json.loads(p.read_text())
        t = (((sm.get("scene") or {}).get("interactions") or {}).get("active_torque") or {}).get("torque")
        s = _read_csv(p.parent / "series.csv")
        ok = s is not None and len(s.get("s_y", ())) > 0
        out.append({"phi": float(sm.get("phi", math.nan)), "torque": t,
                    "striped": bool((sm.get("stripes") or {}).get("striped")),
                    "s_start": float(s["s_y"][0]) if ok else math.nan, "s_end": float(s["s_y"][-1]) if ok else math.nan,
                    "strain": float(s["strain"][-1] - s["strain"][0]) if ok else math.nan})
    return out


def thresholds(pos) -> list[str]:
    """Per phi, where the positive torques run turn striped: "phi 0.6: between 20 and 60" (the
    strongest unstriped torque below the weakest striped one, and that one), "phi 0.3: at or
    below 10" (the weakest torque run is striped), "phi 0.7: above 110" (none striped)."""
    out = []
    for phi in _phis(pos):
        at = [c for c in pos if c.phi == phi]
        st = [c.torque for c in at if c.striped]
        if not st:
            out.append(f"phi {phi:g}: above {max(c.torque for c in at):g} (no run striped)")
            continue
        below = [c for c in at if not c.striped and c.torque < min(st)]
        if not below:
            out.append(f"phi {phi:g}: at or below {min(st):g} (the weakest torque run)")
            continue
        b = max(below, key=lambda c: c.torque)
        late = _onsets([b])  # bands that formed too late in the run to hold most of its window
        out.append(f"phi {phi:g}: between {b.torque:g} and {min(st):g}"
                   + (f" (at {b.torque:g} the bands formed only by strain {late.split(' (')[0]}, late in its run)"
                      if late else ""))
    return out


def negative_torque_verdict(neg):
    """MODEL.md section 8, "|T~_A| lowers eta and eta_rot (more so for negative torque)": over
    the pairs (c, d) of combined points at T~_A < 0 and -T~_A (same phi), per measure the pairs
    where the negative torque's value is lower / higher beyond 2 combined sigma, and the phi at
    which every pair goes one way. Confirmed when both measures are lower in every pair, refuted
    when both are higher in every pair. Returns (verdict, evidence)."""
    def split(measure):
        lower, higher = [], []
        for k, (c, d) in enumerate(neg):
            (m1, e1), (m2, e2) = c.rheo(measure)[:2], d.rheo(measure)[:2]
            s = 2.0 * math.hypot(e1, e2)
            if m1 + s < m2:
                lower.append(k)
            elif m1 > m2 + s:
                higher.append(k)
        return lower, higher

    def where(ks):
        return ", ".join(f"phi {neg[k][0].phi:g} |T~_A| {neg[k][1].torque:g}" for k in ks) or "none"

    n_pairs = len(neg)
    phis = sorted({c.phi for c, _ in neg})
    summary = []
    ways = []  # per measure: (lower in every pair, higher in every pair)
    for measure in ("eta", "eta_rot"):
        lower, higher = split(measure)
        ways.append((len(lower) == n_pairs, len(higher) == n_pairs))
        text = (f"{measure} lower at the negative torque beyond 2 sigma in {len(lower)} of {n_pairs} pairs"
                + (f", higher in {len(higher)} ({where(higher)})" if higher else ""))
        holds = [p for p in phis if all(k in lower for k, (c, _) in enumerate(neg) if c.phi == p)]
        reverses = [p for p in phis if all(k in higher for k, (c, _) in enumerate(neg) if c.phi == p)]
        if holds and reverses:
            text += (f": it holds at phi {', '.join(f'{p:g}' for p in holds)} and reverses at phi "
                     f"{', '.join(f'{p:g}' for p in reverses)}")
        summary.append(text)
    v = CONFIRMED if all(lo for lo, _ in ways) else (REFUTED if all(hi for _, hi in ways) else UNDECIDED)
    per_pair = "; ".join(f"phi {c.phi:g}, |T~_A| {d.torque:g}: eta(-) {_fmt(*c.rheo('eta')[:2])}, eta(+) "
                         f"{_fmt(*d.rheo('eta')[:2])}; eta_rot(-) {_fmt(*c.rheo('eta_rot')[:2])}, eta_rot(+) "
                         f"{_fmt(*d.rheo('eta_rot')[:2])}" for c, d in neg)
    why = "; ".join(summary) + ". Per pair: " + per_pair
    return v, why


def verdicts(comb, fits, alpha, data) -> list[tuple[str, str, str]]:
    sh = _shear(comb)
    out = []
    pos = [c for c in sh if c.torque > 0]
    nonpos = [c for c in sh if c.torque <= 0]
    striped_pos = [c for c in pos if c.striped]
    # 1. stripes for T > 0 above a threshold, none for T <= 0
    if striped_pos and nonpos:
        bad = [c for c in nonpos if c.striped]
        # above a threshold: at each phi no unstriped point at a stronger torque than a striped one,
        # unless a striped state raised to that torque (stage strengthen) keeps its bands: then the
        # random start had not yet formed them (a slow onset), and the torque does support stripes
        raised = sorted(ended(data, "strengthen"), key=lambda r: r["torque"])
        above, held, lost, undecided = [], [], [], False
        for phi in _phis(pos):
            st = [c.torque for c in striped_pos if c.phi == phi]
            un = [c for c in pos if c.phi == phi and not c.striped and st and c.torque > min(st)]
            here = {r["torque"]: r for r in raised if abs(r["phi"] - phi) < 1e-9}
            open_ = [c for c in un if c.torque not in here]
            held += [c for c in un if c.torque in here and here[c.torque]["striped"]]
            lost += [c for c in un if c.torque in here and not here[c.torque]["striped"]]
            if un:
                ons = _onsets([c for c in striped_pos if c.phi == phi])
                above.append(f"phi {phi:g}: striped at T~_A {', '.join(f'{t:g}' for t in sorted(st))}, not at "
                             f"{', '.join(f'{c.torque:g} ({_seed_verdicts(c)})' for c in un)}"
                             + (f"; the bands formed by strain {ons}" if ons else ""))
            if open_:
                above[-1] += "; open: no striped state raised to that torque yet"
                undecided = True
        v = REFUTED if (bad or lost) else (UNDECIDED if undecided else CONFIRMED)
        why = (f"{len(striped_pos)} of {len(pos)} positive-torque points striped; "
               f"{len(nonpos) - len(bad)} of {len(nonpos)} points with T~_A <= 0 not striped "
               f"({', '.join(f'phi {c.phi:g} T~_A {c.torque:g}' for c in nonpos)})")
        why += "; from a random start stripes appear " + "; ".join(thresholds(pos))
        if above:
            why += ("; at low phi the strongest torques form no bands from a random start: " + "; ".join(above)
                    + " (at each phi the stronger the torque, the later the bands form)")
        if raised:
            why += ("; a striped state with the torque raised (stage strengthen, from phi "
                    + ", ".join(sorted({f"{r['phi']:g}" for r in raised})) + f", T~_A {CHANGED['strengthen']:g}): "
                    + ", ".join(f"to {r['torque']:g} {'still striped' if r['striped'] else 'not striped'} after "
                                f"{r['strain']:.0f} units of strain (S(k*_y) {r['s_start']:.3g} -> {r['s_end']:.3g})"
                                for r in raised))
            if held and not lost:
                why += (" (so those torques hold bands once formed; the random starts had not formed them by the end of "
                        "their runs, and whether they would is not shown)")
            if lost:
                why += (" (so the striped range at " + ", ".join(sorted({f"phi {c.phi:g}" for c in lost}))
                        + " ends at a strong torque: not a threshold above which stripes form)")
    else:
        v, why = UNDECIDED, (f"{len(striped_pos)} striped positive-torque points; no T~_A <= 0 point run yet"
                             if not nonpos else "no striped point yet")
    out.append(("Stripes along the flow for T~_A > 0 above a phi-dependent threshold; none for T~_A <= 0", v, why))
    # 2. faster spin on the stripe edges
    rows = []
    for c in striped_pos:
        e, ee, _ = c.value(lambda p: ((p.summary.get("microstructure") or {}).get("spin_edge"),
                                      (p.summary.get("microstructure") or {}).get("spin_edge_err")))
        i, ie, _ = c.value(lambda p: ((p.summary.get("microstructure") or {}).get("spin_interior"),
                                      (p.summary.get("microstructure") or {}).get("spin_interior_err")))
        if math.isfinite(e) and math.isfinite(i):
            rows.append((c, e, ee, i, ie))
    if rows:
        faster = [r for r in rows if r[1] - r[3] > 2 * math.hypot(r[2], r[4])]
        v = CONFIRMED if len(faster) == len(rows) else (REFUTED if not faster else UNDECIDED)
        why = (f"edge/free-rotor spin above the interior's by more than 2 sigma in {len(faster)} of {len(rows)} "
               f"striped points (e.g. phi {rows[0][0].phi:g}, T~_A {rows[0][0].torque:g}: edge "
               f"{_fmt(rows[0][1], rows[0][2])}, interior {_fmt(rows[0][3], rows[0][4])})")
    else:
        v, why = UNDECIDED, "no striped point with the edge/interior spin"
    out.append(("Faster-spinning particles on the stripe edges", v, why))
    # 3. width linear in T, independent of phi for 0.3 <= phi <= 0.5
    f = fits.get("width_conservation") or fits.get("width")
    if f is not None:
        key = "width_conservation" if fits.get("width_conservation") is not None else "width"
        slope_sig = f["p"][0] / f["err"][0]
        per_phi = {}
        for phi in (0.3, 0.4, 0.5):
            sub = [c for c in comb if c.phi == phi]
            g = fit_width(sub, key, (phi, phi))
            if g is not None:
                per_phi[phi] = g
        linear = slope_sig > 3 and f["chi2"] < 4
        why = (f"{key}: slope {_fmt(f['p'][0], f['err'][0])} a per unit T~_A ({slope_sig:.1f} sigma), intercept "
               f"{_fmt(f['p'][1], f['err'][1])} a, reduced chi^2 {f['chi2']:.2g} over {f['n']} points")
        if len(per_phi) >= 2:
            slopes = [(phi, g["p"][0], g["err"][0]) for phi, g in per_phi.items()]
            spread = max(s for _, s, _ in slopes) - min(s for _, s, _ in slopes)
            sig = math.hypot(*[e for _, _, e in slopes[:2]])
            why += "; per phi " + ", ".join(f"{phi:g}: {_fmt(s, e)}" for phi, s, e in slopes)
            v = CONFIRMED if linear and spread < 2 * sig else (REFUTED if spread > 3 * sig else UNDECIDED)
        else:
            v = UNDECIDED
            why += "".join(f"; phi {phi:g} alone: slope {_fmt(g['p'][0], g['err'][0])} a, reduced chi^2 "
                           f"{g['chi2']:.2g} over {g['n']} points" for phi, g in per_phi.items())
            why += "; a slope per phi needs fully developed striped points at two torques for two values of phi"
        # the nested fit with a phi term, for every definition (the study's decides the verdict)
        terms = {k: fit_width_phi(comb, k) for k in WIDTHS}
        g = terms.get(key)
        if g is not None:
            c_sig = abs(g["p"][2]) / g["err"][2]
            if c_sig > 3:
                v = REFUTED
            elif v == CONFIRMED and c_sig > 2:
                v = UNDECIDED
        shown = [(k, g) for k, g in terms.items() if g is not None]
        if shown:
            why += ("; with a term c (phi - 0.4) added to the fit (c beyond 3 sigma: the width depends on phi at "
                    "equal torque): " + ", ".join(
                        f"{WIDTHS[k].split(' (')[0]} c = {_fmt(g['p'][2], g['err'][2])} a "
                        f"({abs(g['p'][2]) / g['err'][2]:.1f} sigma, reduced chi^2 {g['chi2']:.2g}, {g['n']} points)"
                        for k, g in shown))
            if not linear:
                why += (f"; the {key} line misses its points by more than their errors (reduced chi^2 "
                        f"{f['chi2']:.2g} >= 4), so linearity is not shown either")
        th = theory_width(alpha["alpha"], 20.0)
        why += (f". Theory (MODEL.md 8): alpha = {alpha['alpha']:.2f} as written (L_s(20) = {th:.0f} a), "
                f"{alpha['alpha_plus']:.2f} with the Stokes term added; the measured slope is "
                f"{f['p'][0] / alpha['alpha_plus']:.2g} of the latter")
    else:
        v, why = UNDECIDED, "fewer than three striped points at two torques in 0.3 <= phi <= 0.5"
    out.append(("The stripe width grows linearly with T~_A and does not depend on phi for 0.3 <= phi <= 0.5", v, why))
    # 3b. the theory's width law
    if f is not None:
        p0, e0 = f["p"][0], f["err"][0]
        off = {k: (p0 - alpha[k]) / e0 for k in ("alpha", "alpha_plus")}
        v = REFUTED if all(abs(x) > 3 for x in off.values()) else (CONFIRMED if any(abs(x) < 2 for x in off.values())
                                                                    else UNDECIDED)
        if key != "width_conservation":  # the study's own width is the one its theory describes
            v = UNDECIDED
        why = (f"measured slope {_fmt(p0, e0)} a ({key}) against alpha = {alpha['alpha']:.2f} as written "
               f"({off['alpha']:+.0f} sigma) and {alpha['alpha_plus']:.2f} with the Stokes term added "
               f"({off['alpha_plus']:+.0f} sigma); intercept {_fmt(f['p'][1], f['err'][1])} a against "
               f"2 (1 - alpha/3) = {2 * (1 - alpha['alpha_plus'] / 3):.2f} a"
               + ("" if key == "width_conservation" else "; the verdict waits for the fit of the study's own "
                  "(conservation) width"))
    else:
        v, why = UNDECIDED, "no width fit yet"
    out.append(("The pair-balance theory L_s = alpha T~_A + 2 (1 - alpha/3) gives the width (alpha from the "
                "resistance functions)", v, why))
    # 3c. merging below a diameter
    gaps = [(c, c.stripe("gap")[0]) for c in striped_pos if c.developed("width")]
    gaps = [(c, g) for c, g in gaps if math.isfinite(g)]
    if gaps:
        c, g = min(gaps, key=lambda r: r[1])
        v = UNDECIDED
        why = (f"the smallest steady gap is {_fmt(g)} a (phi {c.phi:g}, T~_A {c.torque:g}); no point has gaps near "
               "one diameter, where the study sees bands merge: that needs the dense, strong-torque points")
        why += band_count_history(striped_pos)
    else:
        v, why = UNDECIDED, "no steady striped point"
    out.append(("Stripes merge when the gap drops below a diameter", v, why))
    # 4. larger phi: fewer stripes, narrower gaps
    pairs = []
    for t in sorted({c.torque for c in striped_pos}):
        at = sorted([c for c in striped_pos if c.torque == t], key=lambda c: c.phi)
        for a, b in zip(at, at[1:]):
            pairs.append((t, a, b, a.stripe("mode")[0], b.stripe("mode")[0], a.stripe("gap")[0], b.stripe("gap")[0]))
    if pairs:
        fewer = [r for r in pairs if r[4] < r[3]]
        narrower = [r for r in pairs if r[6] < r[5]]
        v = CONFIRMED if len(fewer) == len(pairs) and len(narrower) == len(pairs) else (
            REFUTED if not fewer and not narrower else UNDECIDED)
        why = "; ".join(f"T~_A {t:g}: phi {a.phi:g} -> {b.phi:g}, m* {ma:.3g} -> {mb:.3g}, gap {_fmt(ga)} -> {_fmt(gb)} a"
                        for t, a, b, ma, mb, ga, gb in pairs)
    else:
        v, why = UNDECIDED, "no torque with striped points at two phi"
    out.append(("Larger phi gives fewer stripes and narrower gaps", v, why))
    # 5. fewer contacts with |T|, |T| lowers eta and eta_rot (a rise within 2 sigma is not against it)
    rows, strains = [], {}
    for phi in _phis(sh):
        at = {c.torque: c for c in sh if c.phi == phi}
        pos_t = sorted(t for t in at if t > 0)
        if len(at) >= 2 and pos_t:
            # the passive end: T~_A = 0 where it was run, else the weakest positive torque (a negative
            # torque has its own effect, the next claim's)
            lo, hi = min((t for t in at if t >= 0), key=abs), max(pos_t)
            nz = min(pos_t)  # eta_rot is undefined at T~_A = 0: its comparison starts at the weakest torque
            rows.append((phi, lo, hi, at[lo].z()[:2], at[hi].z()[:2], at[lo].rheo("eta")[:2], at[hi].rheo("eta")[:2],
                         nz, at[nz].rheo("eta_rot")[:2], at[hi].rheo("eta_rot")[:2]))
            strains[phi] = sorted({at[t].strain for t in (lo, hi, nz)})

    def rises(a, b):  # b above a by more than 2 combined standard errors
        ea = a[1] if math.isfinite(a[1]) else 0.0
        eb = b[1] if math.isfinite(b[1]) else 0.0
        return b[0] - a[0] > 2.0 * math.hypot(ea, eb)

    if rows:
        pairs_of = [[(z0, z1), (e0, e1)] + ([(r0, r1)] if nz != hi else [])
                    for _, lo, hi, z0, z1, e0, e1, nz, r0, r1 in rows]
        against = [r for r, ps in zip(rows, pairs_of) if any(rises(a, b) for a, b in ps)]
        falls = [r for r, ps in zip(rows, pairs_of) if all(b[0] < a[0] for a, b in ps)]
        flat = [r for r, ps in zip(rows, pairs_of) if r not in against and r not in falls]
        # confirmed: a fall of every measure at some phi, and no significant rise of any at any phi
        v = CONFIRMED if falls and not against else (REFUTED if len(against) == len(rows) else UNDECIDED)
        why = "; ".join(f"phi {phi:g}: T~_A {lo:g} -> {hi:g}: Z {_fmt(*z0)} -> {_fmt(*z1)}, eta {_fmt(*e0)} -> {_fmt(*e1)}"
                        + (f", eta_rot (T~_A {nz:g} -> {hi:g}) {_fmt(*r0)} -> {_fmt(*r1)}" if nz != hi else "")
                        for phi, lo, hi, z0, z1, e0, e1, nz, r0, r1 in rows)
        if flat:
            why += ("; within 2 sigma of no change (not against the claim): "
                    + ", ".join(f"phi {r[0]:g}" for r in flat))
        if against:
            why += "; a rise beyond 2 sigma at " + ", ".join(f"phi {r[0]:g}" for r in against)
        # a comparison across runs of different lengths mixes development with the torque's effect
        mixed = [(phi, st) for phi, st in strains.items() if len(st) > 1]
        if mixed:
            why += ("; compared across run lengths (a longer run can still be developing in the shorter's "
                    "window): " + ", ".join(f"phi {phi:g} at strains {' and '.join(f'{x:.0f}' for x in st)}"
                                           for phi, st in mixed))
    else:
        v, why = UNDECIDED, "no phi with two torques"
    out.append(("Active rotors are less in contact than passive ones; |T~_A| lowers eta and eta_rot", v, why))
    # 5b. more so for negative torque
    neg = [(c, d) for c in sh for d in sh if c.phi == d.phi and c.torque < 0 and d.torque == -c.torque]
    if neg:
        v, why = negative_torque_verdict(neg)
    else:
        v, why = UNDECIDED, "needs points at T~_A and -T~_A"
    out.append(("The lowering of eta and eta_rot is stronger for negative torque", v, why))
    # 6. Psi_1 imperfectly odd in T: the odd part dominates, the even part is not zero
    if neg:
        parts = []
        for c, d in neg:
            (pp, pe, _), (pm, me, _) = d.rheo("Psi1"), c.rheo("Psi1")
            err = 0.5 * math.hypot(pe, me)
            parts.append((c.phi, d.torque, 0.5 * (pp - pm), 0.5 * (pp + pm), err, pp, pe, pm, me))
        odd = [r for r in parts if abs(r[2]) > abs(r[3]) and abs(r[3]) > 2 * r[4]]
        v = CONFIRMED if len(odd) == len(parts) else (
            REFUTED if all(abs(r[2]) < abs(r[3]) for r in parts) else UNDECIDED)
        why = "; ".join(f"phi {phi:g}, |T~_A| {t:g}: Psi1(+) {_fmt(pp, pe)}, Psi1(-) {_fmt(pm, me)}: odd part "
                        f"{_fmt(o, e)}, even part {_fmt(ev, e)}" for phi, t, o, ev, e, pp, pe, pm, me in parts)
    else:
        v, why = UNDECIDED, "needs points at T~_A and -T~_A"
    out.append(("Psi_1 is an imperfectly odd function of T~_A", v, why))
    # 7. weakening / reversing the torque re-randomizes; planar extension stays random
    prot, relax = ([(r["torque"], r["striped"]) for r in ended(data, st)] for st in ("protocol", "relax"))
    relax_txt = ("; weakened from T~_A = " + f"{SOURCE_TORQUE:g} (stage relax): "
                 + ", ".join(f"to {t:g} {'still striped' if st else 'not striped'}" for t, st in relax)) if relax else ""
    if prot:
        rnd = [t for t, st in prot if not st]
        v = CONFIRMED if len(rnd) == len(prot) else REFUTED
        why = (f"switched to T~_A = {', '.join(f'{t:g}' for t, _ in prot)}: {len(rnd)} of {len(prot)} not striped "
               "after 30 units of strain" + relax_txt)
    else:
        v, why = UNDECIDED, "the switch to T~_A = 0 and -60 (stage protocol) has not been run at N = 3000" + relax_txt
    out.append(("Weakening or reversing the torque re-randomizes a striped state", v, why))
    ext = [c for c in comb if c.flow != "simple_shear"]
    if ext:
        v = CONFIRMED if not any(c.striped for c in ext) else REFUTED
        parts = []
        for c in ext:
            # the strongest long-wave mode in any direction (the verdict of a non-shear cell), against
            # the stripe mode S(k*_y) of simple shear at the same phi and torque where it was run
            txt = (f"{c.flow} phi {c.phi:g} T~_A {c.torque:g} (Hencky strain {c.strain:.3g}): "
                   f"{'striped' if c.striped else 'not striped'}, strongest long-wave S = "
                   f"{_fmt(*c.stripe('long_wave_s', False)[:2])}")
            shear = [d for d in comb if d.flow == "simple_shear" and d.rate > 0 and d.phi == c.phi and d.torque == c.torque]
            if shear:
                d = shear[0]
                txt += (f"; simple shear at the same phi and T~_A: {'striped' if d.striped else 'not striped'}, "
                        f"S(k*_y) = {_fmt(*d.stripe('s_y', False)[:2])}")
            parts.append(txt)
        why = "; ".join(parts)
    else:
        v, why = UNDECIDED, "the planar-extension control (phi 0.6, T~_A 60) has not been run"
    out.append(("In planar extension the rotors stay randomly distributed", v, why))
    return out


# ----------------------------------------------------------------------------------- the page


def points_table(comb) -> list[str]:
    lines = ["| phi | T~_A | flow | seeds | N | strain (per seed where they differ) | striped (votes; fraction of the window) | trend across the window: S(k*_y) / L_s conservation / L_s half level | onset strain | m* | half-level count = m* (fraction of frames) | L_s conservation | L_s mode | L_s half level | L_s above mean | L_g (half level) | phi_in | eta | eta_rot | Psi_1 | Z |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in comb:
        votes = c.striped_votes()
        lines.append("| " + " | ".join([
            f"{c.phi:g}", f"{c.torque:g}", c.flow + ("" if c.rate > 0 else f" (rate {c.rate:g})"),
            ",".join(map(str, c.seeds)), str(c.n),
            ", ".join(f"{p.strain:g}" for p in sorted(c.runs, key=lambda p: p.seed))
            if len({p.strain for p in c.runs}) > 1 else f"{c.strain:g}",
            f"{'yes' if c.striped else 'no'} ({sum(votes)}/{len(votes)}; {_fmt(c.stripe('striped_fraction', False)[0], nd=2)})",
            (f"{_fmt(c.trend(), nd=2)} / {_fmt(c.width_trend('width_conservation'), nd=2)} / "
             f"{_fmt(c.width_trend('width'), nd=2)}") if math.isfinite(c.trend()) else "not saved",
            ", ".join(_fmt(p.stripes.get("onset")) if p.stripes.get("onset_reached") else "not reached" for p in c.runs),
            _fmt(c.stripe("mode")[0]) + (" (fewer than 3 bands: the width is the box's)" if c.striped and c.stripe("mode")[0] < 3 else ""),
            _fmt(c.stripe("count_matches_mode")[0], nd=2), _fmt(*c.stripe("width_conservation")[:2]), _fmt(*c.stripe("width_mode")[:2]),
            _fmt(*c.stripe("width")[:2]), _fmt(*c.stripe("width_mean")[:2]), _fmt(*c.stripe("gap")[:2]),
            _fmt(*c.stripe("phi_in")[:2], nd=2), _fmt(*c.rheo("eta")[:2]), _fmt(*c.rheo("eta_rot")[:2]),
            _fmt(*c.rheo("Psi1")[:2]) if c.flow == "simple_shear" else "-", _fmt(*c.z()[:2])]) + " |")
    return lines


#: points run with another integrator than the default step: reported beside their default-step twin, kept out
#: of the fits and figures (which use one step throughout)
IMPLICIT_STAGES = ("phase_07_implicit", "phase_06_implicit")


def implicit_section(data, comb) -> list[str]:
    """The points of IMPLICIT_STAGES beside the same (phi, T~_A) at the default step."""
    L = ["## phi 0.6 and 0.7 with the implicit tangential springs", "",
         "The study's scene at T~_A 20, phi 0.7 (stage phase_07_implicit) and phi 0.6 (phase_06_implicit), with "
         "`interactions.frictional_contact.tangential_springs = \"implicit\"` and `run.max_displacement = 5e-3`. At "
         "N = 500, phi 0.7 that setting is as accurate as the resolved step (benchmarks/work_precision/"
         "implicit_springs.md), where the default step is 16% low in eta; at phi 0.5 the default step is converged. "
         "phi 0.6 was not measured at N = 500: its row here measures the default step's bias there directly. Each is "
         "shown beside the same point at the default step (phase_07, phase_06), and kept out of the fits and "
         "figures above, which use the default step throughout.", ""]
    loaded = load_points(data, stages=IMPLICIT_STAGES)
    imp = combine(loaded)
    missing = [st for st in IMPLICIT_STAGES if st not in {p.stage for p in loaded}]
    if missing:
        L += ["*Not yet computed*: " + ", ".join(f"`python examples/study/run.py --stage {st}`" for st in missing)
              + ".", ""]
    if not imp:
        return L
    def same(a, b):
        return abs(a.phi - b.phi) < 1e-9 and abs(a.torque - b.torque) < 1e-9

    twins = [c for c in comb if c.flow == "simple_shear" and c.rate > 0 and any(same(c, x) for x in imp)]
    head, sep, *rows = points_table(twins)
    rows_imp = points_table(imp)[2:]
    L += ["| step " + head, "|---" + sep] + ["| default 1e-2 " + r for r in rows] + \
        ["| implicit springs, 5e-3 " + r for r in rows_imp] + [""]
    for x in imp:
        twin = next((c for c in twins if same(c, x)), None)
        if twin is None:
            continue
        parts = []
        for what, get in (("eta", lambda c: c.rheo("eta")), ("eta_rot", lambda c: c.rheo("eta_rot")),
                          ("Psi_1", lambda c: c.rheo("Psi1")), ("Z", lambda c: c.z())):
            (vi, ei, _), (vd, ed, _) = get(x), get(twin)
            if all(math.isfinite(v) for v in (vi, vd)) and vi != 0:
                sig = math.hypot(ei if math.isfinite(ei) else 0.0, ed if math.isfinite(ed) else 0.0)
                dev = f", {abs(vd - vi) / sig:.1f} sigma" if sig > 0 else ""
                parts.append(f"{what} {vd:.3g} against {vi:.3g} ({vd / vi - 1:+.0%}{dev})")
        verdict = "striped" if x.striped else "not striped"
        twin_v = "striped" if twin.striped else "not striped"
        L += [f"phi {x.phi:g}, T~_A {x.torque:g}: the default step against the implicit springs: "
              + "; ".join(parts) + f". Stripe verdict: {twin_v} at the default step, {verdict} with the implicit "
              "springs.", ""]
    L += ["The bias of the default step measured at N = 500, phi 0.7 (eta -16%, eta_rot -19%, Z -3%, against the "
          "resolved step) is what these rows test at N = 3000 over a developed run; the implicit springs at 5e-3 "
          "stand in for the resolved step (they agree with it within 1 sigma at N = 500, phi 0.7).", ""]
    return L


def remaining(data) -> list[str]:
    from run import STAGES, archive, committed, measured_costs, measured_rate, sources_to_rerun  # the driver's plan

    from activesusp.runner import estimate, parked_summary
    from activesusp.scene import Scene
    from activesusp.sweep import parse_grid, points

    base = Scene.load(HERE / "stripes.toml")
    costs = measured_costs()
    rerun = sources_to_rerun(base, None)  # from the committed data alone

    def rate(sc):  # the driver's cost: the measured s/strain of similar saved points, else the model
        r, _ = measured_rate(sc, costs)
        return r or estimate(sc).get("seconds_per_strain") or 0.0

    out = []
    total = 0.0
    for stage, (grid_items, fixed, *source) in STAGES.items():
        scene = base.with_overrides(fixed) if fixed else base
        todo = [(n, sc) for n, sc in points(scene, parse_grid(grid_items))
                if not committed(stage, n, sc) or (stage, n) in rerun]
        start = 0.0  # a protocol continues its source's state (its clock and phi) from the source's strain
        if source:
            f = data / source[0][0] / source[0][1] / "summary.json"
            src = json.loads(f.read_text()) if f.is_file() else {}
            start = float(src.get("strain", 0.0))
            if src.get("phi"):
                todo = [(n, sc.with_overrides([f"system.phi={src['phi']}"])) for n, sc in todo]
        # a point parked by an earlier session resumes from its parked strain (run.py --park)
        parked = {n: float(parked_summary(archive(stage, n)).get("strain", 0.0)) for n, _ in todo
                  if archive(stage, n).is_file()}
        hours = sum(rate(sc) * max((sc.run.strain or 0.0) - max(start, parked.get(n, 0.0)), 0.0)
                    for n, sc in todo) / 3600
        total += hours
        names = [n + (" (again: a protocol needs its final state)" if (stage, n) in rerun else "")
                 + (f" (parked at strain {parked[n]:.3g} of {sc.run.strain:g})" if n in parked else "")
                 for n, sc in todo]
        if names:
            after = (f", from the final state of {source[0][0]}/{source[0][1]}"
                     + (f", which was saved without it: `--stage {source[0][0]} {stage}` runs it again first"
                        if tuple(source[0]) in rerun else "")) if source else ""
            out.append(f"- `{stage}` (~{hours:.2g} CPU hours): {', '.join(names)} "
                       f"(`python examples/study/run.py --stage {stage} --workers 2`{after})")
    if out:
        out.append(f"- in all ~{total:.2g} CPU hours at the measured cost of the saved points (wall s/strain "
                   "at one run per core; runner.estimate scaled to them where no similar point was run)")
    return out


def build(data: Path, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    pts = load_points(data)
    comb = combine(pts)
    alpha = theory_alpha()
    figs = {}
    figs["width"], fits = figure_width(comb, out, alpha)
    striped = [c for c in _shear(comb) if c.striped]
    phi_in = math.nan
    for key in ("phi_in",):  # the bands' density at the half level: one definition with the fit and the gap
        vals = [v for v in (c.stripe(key)[0] for c in striped) if math.isfinite(v)]
        if vals:
            phi_in = float(np.mean(vals))
            break
    gaps = [c.stripe("gap")[0] for c in striped]
    gap = float(np.nanmin(gaps)) if gaps else math.nan
    figs["phase"] = figure_phase(comb, out, fits.get("width"), phi_in, gap, ended(data, "strengthen"))
    figs["z"] = figure_vs_torque(comb, out, "z_vs_torque", [(lambda c: c.z(), "Z")])
    figs["rheology"] = figure_vs_torque(comb, out, "rheology_vs_torque", [
        (lambda c: c.rheo("eta"), r"$\eta/\eta_0$"), (lambda c: c.rheo("eta_rot"), r"$\eta_{rot}/\eta_0$"),
        (lambda c: c.rheo("Psi1"), r"$\Psi_1/\eta_0$")])
    figs["counts"] = figure_vs_torque(comb, out, "count_gap_vs_torque", [
        (lambda c: c.stripe("mode"), r"$N_s = m^*$"), (lambda c: c.stripe("count"), r"$N_s$ (half level)"),
        (lambda c: c.stripe("gap"), r"$L_g/a$ (half level)")])
    figs["odd_even"] = figure_odd_even(comb, out)
    figs["stationarity"] = figure_stationarity(pts, out)
    figs["profiles"] = figure_profiles(comb, out)
    figs["snapshots"] = figure_snapshots(pts, out, data)
    figs["pair"] = figure_pair(data, out)
    figs["relax"] = figure_relax(data, out)
    claims = verdicts(comb, fits, alpha, data)
    page = render(comb, pts, figs, fits, alpha, claims, phi_in, gap, data)
    target = out / "reproduction.md"
    tmp = target.with_suffix(".tmp")
    tmp.write_text(page)
    tmp.replace(target)
    return target


def _img(figs, key, what):
    return f"![{what}]({figs[key]})" if figs.get(key) else f"*Not yet computed: {what}.*"


def render(comb, pts, figs, fits, alpha, claims, phi_in, gap, data) -> str:
    n_runs = len(pts)
    strains = sorted({p.strain for p in pts})
    rerun = {p.stage for p in load_points(data, stages=IMPLICIT_STAGES)}  # the implicit-springs stages committed
    L = []
    L += ["# Reproducing the study at N = 3000", "",
          "Generated by `python examples/study/report.py` from the committed data in `docs/reproduction/data/`",
          "(it runs nothing; the data come from `python examples/study/run.py`, which prints its plan with",
          "`--list` and skips every point already committed). Do not edit by hand: edit report.py.", "",
          f"{n_runs} runs at N = {', '.join(sorted({str(p.n) for p in pts}))}, strains {', '.join(f'{s:g}' for s in strains)}; "
          "scene `examples/study/stripes.toml` (the study's contact model: relaxation-time dashpot t_n = 1e-3, springs "
          "scaled by the mean radius, mu = 1, lubrication delta = 1e-3, the automatic stiffness at 0.1% overlap). "
          "Steady windows (`activesusp analyze`): MSER for the rheology and Z; for the stripe measures MSER on "
          "log S(k*_y), never before the rheology's and at most the second half of the run. A point is fully "
          f"developed, for a width definition, when that width changes by less than {WIDTH_TREND_MAX:.0%} across "
          "its window (second half against first; the trend columns); S(k*_y) may go on growing as the bands "
          "sharpen at a fixed width. Points still developing are drawn open and left out of that fit; errors are block averages within a run, combined over seeds as report.py's "
          "docstring says. The stripe verdict is the S(k_y) test of docs/analysis.md; the four width definitions "
          "are defined there.", "",
          "Every point runs at the default step bound, `max_displacement = 1e-2`. That step does not resolve the "
          "sticking contacts' tangential springs, at any density (benchmarks/work_precision/resolved_friction.md). "
          "At phi 0.5 the statistics do not show it: at N = 500, T~_A = 20, eta, eta_rot and Z are the same from "
          "1e-2 down to 2.5e-4. At phi 0.7 they do: against the resolved limit (2.5e-4, 3 seeds) the default is "
          "16% low in eta, 19% low in eta_rot and 3% low in Z. So the phi 0.7 rows at low torque (T~_A 20, and "
          "presumably 60) carry that bias. At T~_A 110 the default step is accurate at phi 0.7 (0.0024 a of trajectory "
          "error at strain 0.2 against a resolved step; benchmarks/work_precision/implicit_springs.md). The implicit "
          "tangential springs (`tangential_springs = \"implicit\"`, 5e-3) are as accurate as the resolved step at "
          "phi 0.7, T~_A 20, at 0.66x the default's time; " + ("phi 0.7, T~_A 20 was rerun with them, its stripe verdict "
          "included (the section below); the other phi 0.7 verdicts were not rerun at a resolved step. "
          if "phase_07_implicit" in rerun else "the study's points were not rerun with them, and "
          "the phi 0.7 stripe verdicts were not rerun at a resolved step. ") + (
          "phi 0.6 lies between: its T~_A 20 point was rerun the same way (the section below)."
          if "phase_06_implicit" in rerun else "phi 0.6 lies between and was not measured."), ""]
    L += ["## Verdicts (MODEL.md section 8)", "", "| claim | verdict | evidence |", "|---|---|---|"]
    for claim, v, why in claims:
        L.append(f"| {claim} | **{v}** | {why} |")
    L += ["", "## Stripe width against the torque", "", _img(figs, "width", "L_s against T~_A"), "",
          "Each panel is one width definition (docs/analysis.md); points are striped points (the S(k_y) verdict "
          "in most of the window), error bars the seed-combined errors (for the conservation and mode widths, which divide by the band count, with the box's quantization in quadrature: width / (m* sqrt(12)), report.py's quantization_error); the line is a weighted linear fit over "
          "0.3 <= phi <= 0.5 (covariance scaled by the reduced chi^2 where it exceeds 1), the dotted line the "
          "theory of MODEL.md section 8.", "",
          "| definition | slope (a per unit T~_A) | intercept (a) | reduced chi^2 | points | seeds per point |",
          "|---|---|---|---|---|---|"]
    for key, label in WIDTHS.items():
        f = fits.get(key)
        ns = [len(c.runs) for c in fit_points(comb, key)]
        seeds = f"{min(ns)}" + (f"-{max(ns)}" if max(ns) > min(ns) else "") if ns else "-"
        L.append(f"| {label} | " + (f"{_fmt(f['p'][0], f['err'][0])} | {_fmt(f['p'][1], f['err'][1])} | {f['chi2']:.2g} | {f['n']} | {seeds} |"
                                    if f else "- | - | - | fewer than 3 striped points | - |"))
    single = [c for c in _shear(comb) if 0.3 - 1e-9 <= c.phi <= 0.5 + 1e-9 and c.torque > 0 and c.striped
              and len(c.runs) < 2]
    L += ["", "Striped points of the fit range (0.3 <= phi <= 0.5, T~_A > 0) with a single seed: "
          + (", ".join(f"phi {c.phi:g}, T~_A {c.torque:g}" for c in single) if single else
             "none (every one has at least two; the issue asks two per fit point)") + "."]
    L += ["", f"Theory: with this code's pair resistance functions at contact (delta = {alpha['delta']:g}), "
          f"R^FOmega_L = {alpha['R_FO']:.3f} (6 pi eta0 a^2), R^TOmega_L = {alpha['R_TO']:.3f} (6 pi eta0 a^3), and "
          f"8 pi eta0 a^3 = 1.333: **alpha = {alpha['alpha']:.2f}** as MODEL.md writes it (R^TOmega_L - 8 pi eta0 a^3), "
          f"which predicts L_s = {theory_width(alpha['alpha'], 20):.0f} a at T~_A = 20, several times the box's period; "
          f"with the Stokes term added (the total rotational resistance) alpha = {alpha['alpha_plus']:.2f}, drawn. "
          "The regularized log factor ln(1/delta) makes alpha depend on delta (both resistances are ~ln(1/delta)).", ""]
    L += ["Where the definitions disagree: the half-level count is not the S(k_y) mode in some frames (the "
          "`count_matches_mode` fraction in each summary), and the above-mean runs split bands; the mode and "
          "conservation widths take N_s = m* and cannot disagree with it. The conservation width is the study's "
          "own definition (phi L_box = phi_in N_s L_s), so it is the one to compare with the study's numbers.", ""]
    L += ["## Phase diagram", "", _img(figs, "phase", "phase diagram"), "",
          f"Filled: striped; open: not; orange edge: seeds disagree; star: a striped state with the torque raised "
          f"to that value (stage strengthen), filled where it kept its bands. Boundary: the particle-conservation relation "
          f"L_s = phi L_g / (phi_in - phi) with the fitted width law, phi_in and L_g all of the half-level definition "
          f"(the one measured at every point): the measured phi_in (mean over the striped points: {_fmt(phi_in, nd=3)}) "
          f"and the smallest measured gap "
          f"({_fmt(gap, nd=3)} a), and for assumed phi_in = 0.7, 0.8, 0.9 with L_g = 2a (the study's appendix).", ""]
    L += boundary_table(comb, fits.get("width"), phi_in, gap) + [""]
    L += ["## Contacts, rheology, band count against the torque", "", _img(figs, "z", "Z against T~_A"), "",
          _img(figs, "rheology", "eta, eta_rot, Psi_1 against T~_A"), "",
          _img(figs, "counts", "N_s and L_g against T~_A"), "",
          _img(figs, "odd_even", "lambda_odd and lambda_even against Gamma~ (Psi_1 at +-gammadot with the same T_A)"), ""]
    rows = odd_even_rows(comb)
    if rows:
        L += ["| phi | T~_A | Gamma~ | lambda_odd | lambda_even | Psi_1(-gammadot) from |", "|---|---|---|---|---|---|"]
        L += [f"| {r[0]:g} | {r[1]:g} | {r[2]:.3g} | {_fmt(r[3], r[4])} | {_fmt(r[5], r[6])} | {r[7]} |"
              for r in rows] + [""]
    mirror = mirror_rows(comb)
    if mirror:
        L += ["The mirror check (stage `reverse`: the relative torque T~_A at -gammadot is the mirror image of "
              "T~_A at +gammadot, the same physics, so every measure must agree):", "",
              "| phi | T~_A | measure | +gammadot | -gammadot |", "|---|---|---|---|---|"]
        L += [f"| {r[0]:g} | {r[1]:g} | {r[2]} | {_fmt(r[3], r[4] or None)} | {_fmt(r[5], r[6] or None)} |"
              for r in mirror] + [""]
    L += ["## Stationarity of every point", "", _img(figs, "stationarity", "S(k*_y) and the width against strain"), "",
          "Points committed before the per-frame series were saved (the first width-fit points, seed 1) have their "
          "window averages only: their onset strain and striped fraction are in the table.", ""]
    L += ["## Profiles at phi = 0.5", "", _img(figs, "profiles", "U_x(y), phi(y), spin profiles at phi 0.5"), ""]
    L += ["## Snapshots", "", _img(figs, "snapshots", "snapshots coloured by Omega_z / Omega_0"), ""]
    L += ["## The pair experiment", "", _img(figs, "pair", "relative trajectories of a pair"), "",
          "`activesusp pair --torques 0 20 60 110 -20 -60 -o docs/reproduction/data/pair`: two rotors in shear, "
          "initial y offset of one radius, A upstream at 6 a.", ""]
    L += ["## A striped state after the torque is weakened or raised", "",
          _img(figs, "relax", "S(k*_y) and the width after a sudden change of the torque"), "",
          f"Stage relax: the thick stripes of phi 0.5, T~_A {CHANGED['relax']:g} (width_seed2, strain 100) with the "
          "torque weakened (circles); stage strengthen: the bands of phi 0.3, T~_A "
          f"{CHANGED['strengthen']:g} (long_03, strain 300) with the torque raised to torques where a random start "
          "forms no bands by strain 300 (squares). The verdicts use the stripe test over each run's window.", ""]
    L += ["## Every point", ""] + points_table(comb) + [""]
    L += implicit_section(data, comb)
    L += ["## Not yet run", "", "Continue with the driver (it resumes and skips what is committed):", ""]
    L += remaining(data) or ["- nothing: every stage of run.py is committed"]
    L += [""]
    return "\n".join(L) + "\n"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=str(DATA))
    p.add_argument("--out", default=str(ROOT / "docs"),
                   help="OUT/reproduction.md and OUT/reproduction/figures/ (default: docs)")
    args = p.parse_args(argv)
    target = build(Path(args.data), Path(args.out))
    print(f"-> {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
