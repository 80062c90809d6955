"""Time averages of correlated series: where the steady state starts, and honest error bars.

Two questions are answered for a series ``y`` sampled at strains ``t`` (a column of
``rheology.csv``):

1. **Where does the steady state begin?** :func:`steady_start` uses the Marginal Standard
   Error Rule, MSER (White 1997, *Simulation* 69, 323; White, Cobb & Spratt 2000, Proc.
   Winter Simulation Conf. 755): the truncation point ``d`` is the one minimizing the
   squared standard error of the mean of what is kept,

       MSER(d) = 1/(n-d)^2  sum_{i=d}^{n-1} (y_i - ybar_d)^2,     ybar_d = mean(y_d .. y_{n-1}),

   over ``0 <= d <= n/2``. Discarding the transient lowers the spread around the mean
   faster than it lowers the count, until the transient is gone; after that dropping data
   only costs. Why MSER: it needs no parameter tuned to the noise level (unlike a
   threshold on a running mean or a fit of a relaxation time), it works on one series,
   it is the rule that comes out best in the comparative studies of warm-up detection
   (Hoad, Robinson & Davies 2010, J. Oper. Res. Soc. 61, 1389), and it is cheap
   (O(n) with cumulative sums). Two standard safeguards: the minimum is searched in the
   first half only (a minimum near the end is an artefact of the few points left; White
   1997 reads a minimum at the boundary as "run too short"), and the series may be
   batched into means of ``batch`` consecutive points first (MSER-5 uses 5) to smooth
   the statistic; by default batches of 5 are used when that still leaves >= 10
   batches, single points otherwise. What MSER guarantees: the kept window's mean is off
   by at most about one standard error from the residual transient (it balances the
   transient's bias against the lost samples; on an exponential relaxation in white noise
   the mean bias is ~0.7 standard errors, tests/unit/test_averaging.py); where a stricter
   window is wanted, give the start explicitly.

2. **How uncertain is the mean?** :func:`block_average` uses blocking (Flyvbjerg &
   Petersen 1989, J. Chem. Phys. 91, 461): the series is repeatedly halved by averaging
   neighbouring pairs; at level ``k`` (``n_k`` blocks of ``2^k`` points, variance
   ``s_k^2``) the error estimate ``sqrt(s_k^2 / (n_k - 1))`` grows while the blocks are
   shorter than the correlation time and plateaus once successive blocks are
   independent. The plateau is chosen automatically with Jonsson's test (M. Jonsson 2018,
   Phys. Rev. E 98, 043304): with ``rho_k`` the lag-1 autocorrelation of the level-k
   series, ``M_j = sum_{k >= j} n_k rho_k^2`` is chi^2-distributed with (number of
   levels - j) degrees of freedom when no correlation is left from level ``j`` on; the
   first level where ``M_j`` is below its 99% quantile is the plateau. The test has little
   power against the weak correlation left between *neighbouring* blocks just past the
   correlation time, so the plateau estimate is corrected to first order for it:
   ``err = sqrt(s_k^2 / (n_k - 1)) * sqrt(1 + 2 max(rho_k, 0))`` (the variance of a mean of
   blocks whose only correlation is between neighbours, lag-1 correlation ``rho_k``; the
   first term of the sum Sokal's estimator below carries in full). On AR(1) series with
   phi = 0.9 (tau_int = 9.5 samples) and n = 2^11 .. 2^14 the uncorrected plateau is 10-20%
   low; corrected, the mean ratio to the exact error is 0.97-1.00 (tests/unit/
   test_averaging.py checks the coverage). This is the error bar reported (``err``).

   :func:`autocorr_time` gives the integrated autocorrelation time with Sokal's automatic
   window (Sokal 1997, "Monte Carlo methods in statistical mechanics", Cargese lectures;
   Madras & Sokal 1988): ``tau_int(M) = 1/2 + sum_{t=1}^{M} rho(t)`` with the smallest
   window ``M >= c tau_int(M)``, ``c = 5``; its error bar ``sqrt(2 tau_int var / n)`` is
   reported alongside as ``err_acf`` (a cross-check: the two agree within their own
   uncertainties for a long series; blocking is preferred because it needs no window
   constant and its plateau test says when the series is too short).

Conventions: ``tau_int = 1/2 + sum_t rho(t)`` (in samples), so ``var(mean) = 2 tau_int
var(y) / n`` and the number of effective samples is ``n_eff = n / (2 tau_int)``. The
``tau`` returned by :func:`block_average` is the one implied by its error bar,
``tau = n err^2 / (2 var(y))``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


# ------------------------------------------------------------------------------------------
# steady-state detection (MSER)
def _batch(y: np.ndarray, t: np.ndarray, batch: int):
    k = y.size // batch
    yb = y[: k * batch].reshape(k, batch).mean(axis=1)
    tb = t[: k * batch : batch]
    return yb, tb


def mser(y, batch: int = 1, max_fraction: float = 0.5) -> tuple[int, np.ndarray]:
    """The MSER statistic of ``y`` (batched into means of ``batch`` points).

    Returns ``(d, stat)``: the minimizing truncation ``d`` (in batches) and the statistic
    ``stat[d] = sum_{i>=d} (z_i - zbar_d)^2 / (k - d)^2`` for ``d = 0 .. floor(max_fraction k)``
    (k batches ``z``). Non-finite entries must have been removed."""
    z = np.asarray(y, dtype=np.float64)
    if batch > 1:
        z, _ = _batch(z, np.arange(z.size, dtype=np.float64), batch)
    k = z.size
    if k < 3:
        return 0, np.zeros(max(k, 1))
    dmax = max(0, min(k - 2, int(math.floor(max_fraction * k))))
    # reverse cumulative sums: S1[d] = sum_{i>=d} z_i, S2[d] = sum_{i>=d} z_i^2
    zc = z - z.mean()  # centring keeps the sums well conditioned
    s1 = np.cumsum(zc[::-1])[::-1]
    s2 = np.cumsum((zc * zc)[::-1])[::-1]
    m = k - np.arange(k, dtype=np.float64)
    ss = s2 - s1 * s1 / m  # sum of squared deviations about the kept mean
    stat = np.maximum(ss, 0.0) / (m * m)
    stat = stat[: dmax + 1]
    return int(np.argmin(stat)), stat


class SteadyWindow(NamedTuple):
    """Result of :func:`steady_window`: ``start`` (the t where the window begins), ``index``
    (its row among the finite rows), ``at_limit`` (True: the MSER minimum fell on the
    largest allowed truncation, White's sign of a run too short to be steady, or of a slow
    fluctuation), ``batch`` (points per batch used)."""

    start: float
    index: int
    at_limit: bool
    batch: int


def steady_window(t, y, batch: int | None = None, max_fraction: float = 0.5) -> SteadyWindow:
    """:func:`steady_start` with the details (see :class:`SteadyWindow`)."""
    t = np.asarray(t, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if t.shape != y.shape:
        raise ValueError(f"steady_start: t and y differ in length ({t.size} vs {y.size})")
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    if t.size == 0:
        return SteadyWindow(math.nan, 0, False, 1)
    if t.size < 4:
        return SteadyWindow(float(t[0]), 0, False, 1)
    if batch is None:
        batch = 5 if y.size >= 50 else 1
    batch = max(1, int(batch))
    d, stat = mser(y, batch=batch, max_fraction=max_fraction)
    at_limit = d > 0 and d == stat.size - 1
    return SteadyWindow(float(t[d * batch]), d * batch, bool(at_limit), batch)


def steady_start(t, y, batch: int | None = None, max_fraction: float = 0.5) -> float:
    """Start of the steady state of the series ``y(t)`` by the MSER rule (module docstring).

    ``t``: the strains (or times) of the samples, increasing; ``y``: the values. Rows where
    either is non-finite are ignored. ``batch``: points per batch (None: 5 when that leaves
    at least 10 batches, else 1). ``max_fraction``: the largest fraction of the series that
    may be discarded (0.5, White 1997). Returns the ``t`` where the steady window begins
    (``t[0]`` for a series already steady or too short to tell, fewer than 4 points; NaN
    for no finite point). :func:`steady_window` also says whether the minimum fell on the
    limit (run too short).

    Limitation: with strongly correlated noise a slow fluctuation late in the series can
    pull the minimum towards the limit (over-truncation: less data, not a biased mean).

    >>> import numpy as np
    >>> t = np.arange(200) * 0.1
    >>> y = np.where(t < 5, 10.0, 1.0) + 0.01 * np.sin(7 * t)
    >>> round(steady_start(t, y), 6)
    5.0
    """
    return steady_window(t, y, batch=batch, max_fraction=max_fraction).start


# ------------------------------------------------------------------------------------------
# error bars
class BlockAverage(NamedTuple):
    """``mean``, ``err`` (standard error of the mean, blocking) and ``tau`` (the integrated
    autocorrelation time implied by ``err``, in samples: ``n err^2 / (2 var)``)."""

    mean: float
    err: float
    tau: float


MIN_BLOCKS = 16
"""A plateau with fewer blocks than this is reported as not converged (its error bar's own
relative uncertainty, 1/sqrt(2 (n_k - 1)), is then above 18%)."""


class BlockingResult(NamedTuple):
    """All of the blocking analysis (see :func:`blocking`)."""

    mean: float
    err: float          # standard error of the mean at the chosen level (neighbour-corrected)
    err_err: float      # its own uncertainty, err / sqrt(2 (n_k - 1))
    tau: float          # n err^2 / (2 var(y)), samples
    n: int              # samples
    n_eff: float        # n / (2 tau)
    level: int          # chosen level (block length 2^level samples)
    converged: bool     # False: the plateau has < MIN_BLOCKS blocks (series too short for a firm error bar)
    errors: np.ndarray  # err_k = sqrt(s_k^2 / (n_k - 1)) for every level (uncorrected)
    blocks: np.ndarray  # n_k for every level


def _chi2_99(dof: int) -> float:
    from scipy.stats import chi2

    return float(chi2.ppf(0.99, dof))


def blocking(y) -> BlockingResult:
    """Flyvbjerg-Petersen blocking with Jonsson's automatic plateau test (module docstring).

    Non-finite entries are dropped. At each halving an odd last element is dropped.
    ``err`` is the plateau estimate with the neighbouring-block correction
    ``sqrt(1 + 2 max(rho_k, 0))``.
    ``err`` is NaN for fewer than 2 samples. ``converged`` is False when the plateau level
    has fewer than :data:`MIN_BLOCKS` blocks (the error bar is then rough) or, rarely, when no
    level passes the test (``err`` is then the largest estimate over the levels with at
    least 4 blocks). No test can see a correlation longer than the series: a series
    shorter than a few correlation times gives a plateau that is too low and may still be
    reported as converged; compare ``tau`` with the length of the window."""
    x = np.asarray(y, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    n = x.size
    nan = math.nan
    if n == 0:
        return BlockingResult(nan, nan, nan, nan, 0, nan, 0, False, np.zeros(0), np.zeros(0, int))
    mean = float(x.mean())
    if n < 2:
        return BlockingResult(mean, nan, nan, nan, n, nan, 0, False, np.zeros(0), np.zeros(0, int))
    var0 = float(x.var(ddof=1))
    errs, nks, rho2n, rhos = [], [], [], []
    while x.size >= 2:
        nk = x.size
        mu = x.mean()
        dev = x - mu
        s2 = float(np.dot(dev, dev) / nk)
        g1 = float(np.dot(dev[:-1], dev[1:]) / nk)
        errs.append(math.sqrt(s2 / (nk - 1)))
        nks.append(nk)
        rhos.append(g1 / s2 if s2 > 0 else 0.0)
        rho2n.append(nk * rhos[-1] ** 2)
        if nk % 2:
            x = x[:-1]
        x = 0.5 * (x[0::2] + x[1::2])
    errs_a, nks_a = np.array(errs), np.array(nks, dtype=int)
    K = len(errs)
    M = np.cumsum(np.array(rho2n)[::-1])[::-1]  # M_j = sum_{k>=j} n_k rho_k^2
    level = None
    for j in range(K):
        if M[j] < _chi2_99(K - j):
            level = j
            break
    if level is None:  # (rare: the last level nearly always passes)
        ok = np.nonzero(nks_a >= 4)[0]
        level = int(ok[np.argmax(errs_a[ok])]) if ok.size else 0
        converged = False
    else:
        converged = bool(nks_a[level] >= MIN_BLOCKS)
    err = float(errs_a[level]) * math.sqrt(1.0 + 2.0 * max(rhos[level], 0.0))
    err_err = err / math.sqrt(2.0 * (nks_a[level] - 1))
    tau = n * err * err / (2.0 * var0) if var0 > 0 else 0.5
    n_eff = n / (2.0 * tau) if tau > 0 else float(n)
    return BlockingResult(mean, err, err_err, tau, n, n_eff, level, converged, errs_a, nks_a)


def half_trend(y) -> float:
    """The drift of a series across its window: the mean of its second half over the mean of its
    first, minus 1 (NaN for fewer than 4 points or a first-half mean of zero). A stationary
    series keeps it within its noise; a growing one does not."""
    v = np.asarray(y, dtype=np.float64)
    if v.size < 4:
        return math.nan
    h = v.size // 2
    first = v[:h].mean()
    return float(v[h:].mean() / first - 1.0) if first != 0 else math.nan


def block_average(y) -> BlockAverage:
    """Mean of a correlated series with its standard error by blocking.

    Returns ``BlockAverage(mean, err, tau)``: ``err`` from Flyvbjerg-Petersen blocking at the
    plateau found by Jonsson's test, ``tau = n err^2 / (2 var(y))`` the integrated
    autocorrelation time (samples) that error implies (``n_eff = n / (2 tau)``). See
    :func:`blocking` for the details and :func:`autocorr_time` for Sokal's estimate.

    >>> import numpy as np
    >>> m, e, tau = block_average(np.random.default_rng(0).normal(size=4096))
    >>> abs(m) < 4 * e and 0.9 * 4096**-0.5 < e < 1.1 * 4096**-0.5
    True
    """
    r = blocking(y)
    return BlockAverage(r.mean, r.err, r.tau)


def autocorrelation(y) -> np.ndarray:
    """Normalized autocorrelation function rho(t), t = 0 .. n-1 (FFT, biased estimator)."""
    x = np.asarray(y, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return np.zeros(0)
    x = x - x.mean()
    m = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(x, n=m)
    acf = np.fft.irfft(f * np.conj(f), n=m)[:n]
    return acf / acf[0] if acf[0] > 0 else np.r_[1.0, np.zeros(n - 1)]


def autocorr_time(y, c: float = 5.0) -> tuple[float, bool]:
    """Integrated autocorrelation time (samples) with Sokal's automatic window.

    ``tau_int(M) = 1/2 + sum_{t=1}^{M} rho(t)``, M the smallest window with
    ``M >= c tau_int(M)`` (c = 5). Returns ``(tau_int, reliable)``; ``reliable`` is False when
    no such window exists within the series (then the value at the largest window, n/2, is
    returned) or the series is shorter than 50 tau_int (Sokal's rule of thumb)."""
    rho = autocorrelation(y)
    n = rho.size
    if n < 2:
        return math.nan, False
    taus = 0.5 + np.cumsum(rho[1:])  # taus[M-1] = tau_int(M)
    win = np.arange(1, n)
    ok = np.nonzero(win >= c * taus)[0]
    if ok.size:
        tau = float(taus[ok[0]])
        reliable = n >= 50 * tau
    else:
        tau = float(taus[min(n // 2, n - 1) - 1]) if n > 2 else float(taus[0])
        reliable = False
    return max(tau, 0.5) if math.isfinite(tau) else tau, reliable


def acf_error(y, c: float = 5.0) -> tuple[float, float]:
    """``(err, tau_int)``: standard error of the mean ``sqrt(2 tau_int var / n)`` with Sokal's
    tau_int (:func:`autocorr_time`)."""
    x = np.asarray(y, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    if x.size < 2:
        return math.nan, math.nan
    tau, _ = autocorr_time(x, c)
    return math.sqrt(2.0 * tau * float(x.var(ddof=1)) / x.size), tau


__all__ = ["half_trend", "steady_start", "steady_window", "SteadyWindow", "mser", "block_average", "blocking", "BlockAverage", "BlockingResult",
           "autocorrelation", "autocorr_time", "acf_error"]
