"""The 95 % intervals of an output-error fit whose residuals are correlated in time, and the
residuals' whiteness: the one method behind `identify`'s intervals (docs/analysis.md).

Closed-loop flight data never leaves white residuals (lag-one correlation 0.97-0.99 at
10 Hz: the gusts move the speed through the rotor drag), so the textbook least-squares
covariance would be far too narrow. Here:
1. the residuals are modelled as autoregressive noise, AR(p) with p up to `MAX_ORDER`
   chosen by Akaike's criterion (Burg's method);
2. the parameters' covariance is the least-squares sandwich under that noise,
   (J'J)^-1 J' S J (J'J)^-1 with S the AR model's covariance, J the fit's Jacobian;
3. a parameter of fixed sign (a gain, a time constant, a delay) gets its interval on its
   logarithm, exp(+-1.96 se / |value|) times the value: asymmetric, and never crossing zero;
   a signed one (a trim) the plain value +- 1.96 se.
A parameter at a bound of its search, or whose interval spans more than `MAX_SPAN` (a factor
between its ends), is not identifiable from the data: its interval is NaN. The whiteness
check (Ljung-Box) says whether the residuals are white, and whether the AR model's
innovations are, which is what the intervals rest on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular
from scipy.signal import lfilter
from scipy.stats import chi2
from scipy.stats import t as student_t

__all__ = ["Interval", "Whiteness", "fit_intervals", "ratio_interval", "whiteness"]

MAX_ORDER = 20
"""The highest order of the residuals' AR model."""
MAX_SPAN = 100.0
"""An interval whose ends differ by more than this factor says the data does not fix the
parameter (K and tau trading along a ridge, a 1 ms lag seen at 50 Hz)."""
LAGS = 20
"""Autocorrelation lags the Ljung-Box test sums."""


@dataclass(frozen=True)
class Interval:
    """A 95 % interval [low, high]; NaN ends: not identifiable from the data."""

    low: float
    high: float

    @property
    def identified(self) -> bool:
        """Both ends finite."""
        return math.isfinite(self.low) and math.isfinite(self.high)

    def holds(self, x: float) -> bool:
        """x inside the interval."""
        return self.identified and self.low <= x <= self.high

    def judge(self, lo: float, hi: float) -> str:
        """Against a range [lo, hi]: "inside", "outside" (disjoint), "overlaps", or
        "unidentified"."""
        if not self.identified:
            return "unidentified"
        if lo <= self.low and self.high <= hi:
            return "inside"
        if self.high < lo or self.low > hi:
            return "outside"
        return "overlaps"

    def text(self, digits: int = 2) -> str:
        """ "[low, high]" to `digits` decimals, or "[not identifiable]"."""
        if not self.identified:
            return "[not identifiable]"
        return f"[{self.low:.{digits}f}, {self.high:.{digits}f}]"

    def as_list(self) -> list[float | None]:
        """[low, high] for JSON (None: not identifiable)."""
        return [self.low, self.high] if self.identified else [None, None]


UNIDENTIFIED = Interval(math.nan, math.nan)


@dataclass(frozen=True)
class Whiteness:
    """The residuals' correlation, and whether their AR model leaves white innovations."""

    lag1: float
    """The residuals' lag-one autocorrelation."""
    p_residuals: float
    """Ljung-Box p-value of the residuals (small: not white)."""
    order: int
    """The order p of the residuals' AR model behind the intervals."""
    p_innovations: float
    """Ljung-Box p-value of that model's innovations (small: the model misses structure)."""

    def text(self) -> str:
        """One line for the terminal."""
        raw = "white" if self.p_residuals >= 0.05 else "not white"
        model = "white" if self.p_innovations >= 0.05 else "NOT white"
        return (
            f"residuals lag-1 {self.lag1:.2f}, {raw} (Ljung-Box p {_p(self.p_residuals)}); "
            f"their AR({self.order}) innovations {model} (p {_p(self.p_innovations)})"
        )


def _p(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _autocovariance(x: np.ndarray, lags: int) -> np.ndarray:
    x = x - x.mean()
    n = len(x)
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(x, size)
    return np.fft.irfft(f * np.conj(f), size)[: lags + 1] / n


def _ar_model(res: np.ndarray) -> tuple[np.ndarray, float]:
    """The residuals' AR polynomial [1, a1, ... ap] and innovation variance: Burg's method
    (less biased than Yule-Walker's near a unit root, where flight residuals are), p by
    Akaike's criterion."""
    f = np.asarray(res, float) - float(np.mean(res))
    n = len(f)
    err = float(f @ f) / n
    a = np.ones(1)
    if not err > 0:
        return a, 0.0
    best = (n * math.log(err), a, err)
    b = f.copy()
    for k in range(1, min(MAX_ORDER, n // 10) + 1):
        ff, bb = f[1:], b[:-1]
        refl = -2.0 * float(ff @ bb) / float(ff @ ff + bb @ bb)
        a = np.concatenate((a, [0.0])) + refl * np.concatenate(([0.0], a[::-1]))
        f, b = ff + refl * bb, bb + refl * ff
        err *= 1.0 - refl * refl
        aic = n * math.log(err) + 2 * k
        if aic < best[0]:
            best = (aic, a, err)
    return best[1], best[2]


def _ljung_box(x: np.ndarray, dof_used: int = 0) -> float:
    n = len(x)
    h = min(max(LAGS, 2 * dof_used), n // 5)
    if h <= dof_used or n < 10:
        return math.nan
    r = _autocovariance(x, h)
    if not r[0] > 0:
        return 1.0
    rho = r[1:] / r[0]
    q = n * (n + 2) * float(np.sum(rho**2 / (n - np.arange(1, h + 1))))
    return float(chi2.sf(q, h - dof_used))


def whiteness(res: np.ndarray) -> Whiteness:
    """How white the residuals `res` are, and their AR model's innovations."""
    res = np.asarray(res, float)
    a, _ = _ar_model(res)
    r = _autocovariance(res, 1)
    lag1 = float(r[1] / r[0]) if r[0] > 0 else 0.0
    innovations = lfilter(a, [1.0], res - res.mean())[len(a) :]
    order = len(a) - 1
    return Whiteness(lag1, _ljung_box(res), order, _ljung_box(innovations, order))


@dataclass(frozen=True)
class Spread:
    """The covariance of the parameters (of their logarithms, where their sign is fixed)
    and the quantile their intervals take."""

    cov: np.ndarray
    quantile: float


def _covariance(jac: np.ndarray, res: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The sandwich covariance of the parameters under the residuals' AR noise, and the
    degrees of freedom of its estimate (None: the Jacobian is singular)."""
    a, s2 = _ar_model(res)
    q, rr = np.linalg.qr(jac)
    if np.min(np.abs(np.diag(rr))) < 1e-12 * max(np.max(np.abs(np.diag(rr))), 1e-300):
        return None
    # cov = J+ S J+' with J+ = (J'J)^-1 J' = R^-1 Q' and S = s2 H H', H the AR model's
    # impulse response (lower triangular): H' J+' filters J+' backwards in time
    pinv = solve_triangular(rr, q.T)
    z = lfilter([1.0], a, pinv.T[::-1], axis=0)[::-1]
    # the noise's power at low frequencies, where the parameters are, is estimated from
    # about n var(e) / S(0) independent stretches, less one per parameter fitted: Student's
    # t of as many degrees of freedom
    long_run = s2 / float(np.sum(a)) ** 2
    dof = len(res) * float(np.var(res)) / long_run if long_run > 0 else len(res)
    return s2 * z.T @ z, max(dof - jac.shape[1], 1.0)


def fit_intervals(
    x: np.ndarray,
    jac: np.ndarray,
    res: np.ndarray,
    signed: tuple[bool, ...],
    at_bound: np.ndarray,
) -> tuple[list[Interval], Spread | None]:
    """Each parameter's 95 % interval (on its logarithm unless `signed`) from the fit's
    solution `x`, Jacobian and residuals, and the spread behind them; NaN for one at a bound
    (`at_bound`) or not fixed by the data."""
    found = _covariance(np.asarray(jac, float), np.asarray(res, float))
    if found is None:
        return [UNIDENTIFIED] * len(x), None
    cov, dof = found
    with np.errstate(divide="ignore"):
        scale = np.where(signed, 1.0, 1.0 / np.abs(x))  # d log|v| = dv / |v|
    spread = Spread(cov * np.outer(scale, scale), float(student_t.ppf(0.975, dof)))
    out = []
    for i, (v, s) in enumerate(zip(x, signed, strict=True)):
        se = math.sqrt(spread.cov[i, i]) if spread.cov[i, i] >= 0 else math.nan
        if at_bound[i] or not math.isfinite(se):
            out.append(UNIDENTIFIED)
        elif s:
            out.append(Interval(v - spread.quantile * se, v + spread.quantile * se))
        else:
            out.append(_log_interval(float(v), se, spread.quantile))
    return out, spread


def ratio_interval(x: np.ndarray, spread: Spread | None, i: int, j: int) -> Interval:
    """The interval of x[i] / x[j] (both of fixed sign) from the covariance of their
    logarithms: sharp where the two trade along a ridge."""
    if spread is None:
        return UNIDENTIFIED
    c = spread.cov
    se = math.sqrt(max(float(c[i, i] + c[j, j] - 2.0 * c[i, j]), 0.0))
    return _log_interval(float(x[i] / x[j]), se, spread.quantile)


def _log_interval(v: float, se: float, q: float) -> Interval:
    """exp(+-q se) times v; NaN past `MAX_SPAN` or without a finite se."""
    if not math.isfinite(se) or 2 * q * se > math.log(MAX_SPAN):
        return UNIDENTIFIED
    lo, hi = sorted((v * math.exp(-q * se), v * math.exp(q * se)))
    return Interval(lo, hi)
