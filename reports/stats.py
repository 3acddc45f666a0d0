"""Intervals and tests for satisfaction rates, by scipy: the Wilson score interval of a rate,
McNemar's exact test and a paired bootstrap interval for two methods on the same
specifications. Everything is at 95% and seeded (:data:`SEED`), so a report rebuilt from the
same files has the same numbers."""

from __future__ import annotations

import numpy as np
from scipy.stats import binomtest, bootstrap

CONFIDENCE = 0.95
SEED = 0  # the paired bootstrap's generator seed
RESAMPLES = 9999


def successes(rate: float | None, trials: int | None) -> int | None:
    """The count behind a rate of ``trials`` (``rate * trials`` where that is a whole number,
    else ``None``: the rate is not a count over those trials)."""
    if rate is None or not trials or trials < 0:
        return None
    k = round(rate * trials)
    return k if abs(k - rate * trials) < 1e-6 * max(1, trials) and 0 <= k <= trials else None


def wilson(k: int | None, n: int | None, confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """The Wilson score interval of ``k`` successes in ``n`` trials; ``None`` without trials."""
    if k is None or not n:
        return None
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def mcnemar_exact(b: int, c: int) -> float:
    """McNemar's exact test of two paired binary outcomes from their discordant counts (``b``:
    only the first succeeded, ``c``: only the second): the two-sided binomial test of
    ``min(b, c)`` in ``b + c`` at 1/2; 1.0 without discordant pairs."""
    if b + c == 0:
        return 1.0
    return float(binomtest(min(b, c), b + c, 0.5).pvalue)


def _mean_difference(y, x, axis=-1):
    return np.mean(y, axis=axis) - np.mean(x, axis=axis)


def paired_bootstrap(x, y, confidence: float = CONFIDENCE, resamples: int = RESAMPLES,
                     seed: int = SEED) -> tuple[float, float | None, float | None]:
    """``mean(y) - mean(x)`` over paired observations (``x[i]`` and ``y[i]`` on the same
    specification) with its percentile bootstrap interval, pairs resampled together
    (``scipy.stats.bootstrap(paired=True)``, ``resamples`` draws from a generator seeded with
    ``seed``): (difference, low, high); the interval is ``None`` with fewer than two pairs."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"paired samples must be two 1-d arrays of one length, not {x.shape} and {y.shape}")
    if len(x) == 0:
        raise ValueError("no paired observations")
    diff = float(y.mean() - x.mean())
    if len(x) < 2:
        return diff, None, None
    d = y - x
    if np.all(d == d[0]):  # every resample has the same difference: the interval is that point
        return diff, diff, diff
    res = bootstrap((y, x), _mean_difference, paired=True, vectorized=True, n_resamples=resamples,
                    confidence_level=confidence, method="percentile", rng=np.random.default_rng(seed))
    return diff, float(res.confidence_interval.low), float(res.confidence_interval.high)
