"""Small-sample statistics without scipy: Student's t quantile and confidence intervals.

Every 95% interval of the project (the experiment's table and figures, the sweep's
figures) is ``mean ± t(0.975, n - 1) · s / √n``: Student's t with n − 1 degrees of
freedom, not the normal 1.96, which is too narrow at the paper's few dozen runs (at 10
runs it is 2.262). The t distribution's tail is the regularised incomplete beta function,
evaluated by its continued fraction and inverted by safeguarded Newton steps; results
agree with scipy's ``t.ppf`` to about 1e-12.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

_EPS = 1e-15
_MAX_TERMS = 10_000


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, _MAX_TERMS):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((qam + m2) * (a + m2)),
                    -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < _EPS:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """The regularised incomplete beta function I_x(a, b), for a, b > 0 and 0 <= x <= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                 + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _beta_cf(a, b, x) / a
    return 1.0 - math.exp(log_front) * _beta_cf(b, a, 1.0 - x) / b


def t_sf(t: float, df: float) -> float:
    """P(T > t) for Student's t with ``df`` degrees of freedom."""
    tail = 0.5 * betainc(df / 2.0, 0.5, df / (df + t * t))
    return tail if t >= 0 else 1.0 - tail


def t_pdf(t: float, df: float) -> float:
    log_c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    return math.exp(log_c - (df + 1) / 2 * math.log1p(t * t / df))


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df`` > 0 degrees of freedom
    (``t_quantile(0.975, 9)`` = 2.262157...)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p = {p}: must be in (0, 1)")
    if not df > 0:
        raise ValueError(f"df = {df}: must be > 0")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    if p == 0.5:
        return 0.0
    if df == 1:
        return math.tan(math.pi * (p - 0.5))
    if df == 2:
        return (2 * p - 1) / math.sqrt(2 * p * (1 - p))
    q = 1.0 - p  # the upper tail to reach
    z = NormalDist().inv_cdf(p)
    x = z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2)
    lo, hi = 0.0, max(x, 1.0)
    while t_sf(hi, df) > q:  # bracket the root: the tail falls as t grows
        lo, hi = hi, 2 * hi
    x = min(max(x, lo), hi)
    for _ in range(100):
        f = t_sf(x, df) - q
        if f > 0:
            lo = x
        else:
            hi = x
        step = f / t_pdf(x, df)
        nxt = x + step
        if not lo < nxt < hi:  # Newton left the bracket: bisect instead
            nxt = (lo + hi) / 2
        if abs(nxt - x) <= 1e-14 * max(1.0, abs(x)):
            return nxt
        x = nxt
    return x


def half_width(a: np.ndarray, axis: int = 0, level: float = 0.95) -> np.ndarray | float:
    """Half-width of the ``level`` confidence interval of the mean of ``a`` along ``axis``:
    t(1 - (1 - level) / 2, n - 1) · s / √n (zero for a single sample)."""
    a = np.asarray(a, dtype=float)
    n = a.shape[axis]
    if n < 2:
        out = np.zeros(np.delete(a.shape, axis)) if a.ndim > 1 else 0.0
        return out
    k = t_quantile(1.0 - (1.0 - level) / 2.0, n - 1)
    h = k * a.std(axis=axis, ddof=1) / math.sqrt(n)
    return float(h) if np.ndim(h) == 0 else h
