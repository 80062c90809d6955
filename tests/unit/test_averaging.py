"""Steady-state detection (MSER) and error bars of correlated series (blocking, Sokal)."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from activesusp.analysis.averaging import (autocorr_time, block_average, blocking, mser, steady_start,
                                           steady_window)


def ar1(rng, phi, n, r=1, burn=2000):
    """r independent stationary AR(1) series x_t = phi x_{t-1} + e_t with unit variance."""
    e = rng.normal(size=(r, n + burn)) * math.sqrt(1.0 - phi * phi)
    return lfilter([1.0], [1.0, -phi], e, axis=1)[:, burn:]


def ar1_error(phi, n):
    """Exact standard error of the mean of n samples of a unit-variance AR(1) series."""
    g = (1 + phi) / (1 - phi) - 2 * phi * (1 - phi**n) / (n * (1 - phi) ** 2)
    return math.sqrt(g / n)


# --------------------------------------------------------------------------------------------
def test_block_average_covers_the_true_mean_at_the_stated_rate():
    """1-sigma intervals of 400 independent AR(1) series (phi = 0.9, tau_int = 9.5 samples,
    n = 8192) contain the true mean in 68.3% of them. The count is binomial: sd =
    sqrt(0.683 0.317 / 400) = 0.023; we accept 3 sd (+-0.07). The naive iid error bar
    would cover only ~18%, so the test has the power to catch an unblocked estimate."""
    rng = np.random.default_rng(12345)
    R, n, phi, mu = 400, 8192, 0.9, 2.5
    x = ar1(rng, phi, n, R) + mu
    res = [block_average(row) for row in x]
    means = np.array([r.mean for r in res])
    errs = np.array([r.err for r in res])
    coverage = np.mean(np.abs(means - mu) < errs)
    assert abs(coverage - 0.683) < 3 * math.sqrt(0.683 * 0.317 / R), coverage
    exact = ar1_error(phi, n)
    assert 0.9 < errs.mean() / exact < 1.1
    # the implied integrated autocorrelation time: (1 + phi) / (2 (1 - phi)) = 9.5 samples
    taus = np.array([r.tau for r in res])
    assert 8.0 < np.median(taus) < 11.0
    naive = np.mean(np.abs(means - mu) < x.std(axis=1) / math.sqrt(n))
    assert naive < 0.3


def test_block_average_of_white_noise_is_the_iid_error():
    rng = np.random.default_rng(7)
    y = rng.normal(size=4096) * 3.0
    m, e, tau = block_average(y)
    assert abs(e / (3.0 / 64.0) - 1) < 0.1
    assert 0.4 < tau < 0.65
    b = blocking(y)
    assert b.converged and b.level <= 2 and b.n == 4096


def test_blocking_flags_a_plateau_with_few_blocks():
    rng = np.random.default_rng(3)
    assert not blocking(rng.normal(size=12)).converged  # 12 rows: a rough error bar
    b = blocking(ar1(rng, 0.9, 8192)[0])
    assert b.converged and b.blocks[b.level] >= 16 and 3 <= b.level <= 8


def test_sokal_autocorrelation_time_of_ar1():
    rng = np.random.default_rng(11)
    phi = 0.9
    taus = [autocorr_time(row)[0] for row in ar1(rng, phi, 2**15, 8)]
    assert abs(np.mean(taus) / ((1 + phi) / (2 * (1 - phi))) - 1) < 0.1
    tau, reliable = autocorr_time(ar1(rng, phi, 2**15)[0])
    assert reliable


def test_block_average_edge_cases():
    m, e, tau = block_average([1.0, np.nan, 3.0])
    assert m == 2.0 and math.isfinite(e)
    m, e, tau = block_average([5.0])
    assert m == 5.0 and math.isnan(e)
    m, e, tau = block_average([])
    assert math.isnan(m)
    m, e, tau = block_average(np.full(64, 4.0))
    assert m == 4.0 and e == 0.0


# --------------------------------------------------------------------------------------------
def test_steady_start_finds_an_exponential_transient():
    """y = 1 + 5 exp(-t/2) + white noise (sd 0.2), t in [0, 50): the transient is at the
    noise level at t = 2 ln(25) = 6.4. MSER must discard the visible transient (start > 4,
    where it is still 3.4 noise sd) without throwing away the steady data (start well below
    the half-way limit 25), and leave a residual bias of the kept mean below one error bar
    (MSER balances bias against variance: ~0.7 error bars here, by design)."""
    rng = np.random.default_rng(2024)
    t = np.arange(0.0, 50.0, 0.05)
    starts, biases = [], []
    for _ in range(50):
        y = 1.0 + 5.0 * np.exp(-t / 2.0) + 0.2 * rng.normal(size=t.size)
        s = steady_start(t, y)
        starts.append(s)
        m, e, _ = block_average(y[t >= s])
        biases.append((m - 1.0) / e)
    starts = np.array(starts)
    assert starts.min() > 4.0 and starts.max() < 20.0
    assert 5.0 < np.median(starts) < 11.0
    assert 0.0 < np.mean(biases) < 1.0


def test_steady_start_on_a_step_and_a_stationary_series():
    t = np.arange(300) * 0.1
    rng = np.random.default_rng(5)
    y = np.where(t < 8.0, 4.0, 0.0) + 0.1 * rng.normal(size=t.size)
    assert abs(steady_start(t, y) - 8.0) <= 0.5
    w = steady_window(t, rng.normal(size=t.size))  # already steady: at most half discarded
    assert w.start <= t[t.size // 2]


def test_steady_start_short_and_nan():
    assert steady_start([0.0, 1.0, 2.0], [5.0, 1.0, 1.0]) == 0.0
    t = np.arange(40.0)
    y = np.where(t < 10, 3.0, 1.0) + 0.01 * np.cos(t)
    y[[3, 20]] = np.nan
    assert steady_start(t, y) == pytest.approx(10.0)
    assert math.isnan(steady_start([0.0, 1.0], [np.nan, np.nan]))
    with pytest.raises(ValueError):
        steady_start([0.0, 1.0], [1.0])


def test_mser_statistic_matches_its_definition():
    rng = np.random.default_rng(0)
    z = rng.normal(size=40)
    d, stat = mser(z)
    for k in (0, 5, 20):
        rest = z[k:]
        assert stat[k] == pytest.approx(np.sum((rest - rest.mean()) ** 2) / rest.size**2)
    assert stat.size == 21 and d == int(np.argmin(stat))


def test_half_trend_is_the_drift_between_the_halves():
    from activesusp.analysis.averaging import half_trend

    assert half_trend([1.0, 1.0, 2.0, 2.0]) == 1.0
    assert half_trend([2.0, 2.0, 2.0, 2.0, 2.0]) == 0.0  # odd length: the middle point joins the second half
    assert math.isnan(half_trend([1.0, 2.0, 3.0]))
