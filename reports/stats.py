"""Intervals and tests for satisfaction rates, by scipy and numpy: the Wilson score interval of
a single run's rate, McNemar's exact test and a paired bootstrap interval for two methods on the
same specifications; for rates pooled over seeds, the cluster bootstrap (a specification with
all its seeds is one cluster) and a t test over the specifications' mean differences; the TOST
of equivalence within a margin, Holm's adjustment within a family, and the verdict of a paired
comparison. Everything is at 95% and seeded (:data:`SEED`), so a report rebuilt from the same
files has the same numbers."""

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


MARGIN = 0.05  # the default equivalence margin of a paired difference (rates: +-5 points)
ALPHA = 0.05  # the level of the difference and equivalence tests behind a verdict


def cluster_bootstrap(values, confidence: float = CONFIDENCE, resamples: int = RESAMPLES,
                      seed: int = SEED) -> tuple[float, float | None, float | None]:
    """The mean of ``values`` (specifications x seeds, ``NaN`` where a seed did not evaluate a
    specification) with its percentile bootstrap interval, clustered: specifications (rows) are
    resampled with all their seeds; with three or more seeds the seeds (columns) are resampled
    too, independently (the two-way bootstrap of crossed random effects). The specifications'
    draws come from a generator seeded with ``seed``, the seeds' from one seeded ``seed + 1``,
    so a matrix whose seeds are identical copies of one column has exactly that column's
    interval: repeating a run adds no information and makes no interval narrower.
    -> (mean, low, high); the interval is ``None`` with fewer than two specifications."""
    m = np.asarray(values, dtype=float)
    if m.ndim == 1:
        m = m[:, None]
    if m.ndim != 2 or m.size == 0:
        raise ValueError(f"expected a non-empty specifications x seeds matrix, not shape {m.shape}")
    seen = ~np.isnan(m)
    if not seen.any(axis=1).all():
        raise ValueError("every specification needs at least one seed's value")
    sums, counts = np.where(seen, m, 0.0), seen.astype(float)
    mean = float(sums.sum() / counts.sum())
    n, s = m.shape
    if n < 2:
        return mean, None, None
    rows = np.random.default_rng(seed).integers(0, n, size=(resamples, n))
    if s < 3:
        row_sums, row_counts = sums.sum(axis=1), counts.sum(axis=1)
        stats = row_sums[rows].sum(axis=1) / row_counts[rows].sum(axis=1)
    else:
        cols = np.random.default_rng(seed + 1).integers(0, s, size=(resamples, s))
        stats = np.empty(resamples)
        for start in range(0, resamples, 256):  # (chunk, n, s) at a time
            r, c = rows[start:start + 256], cols[start:start + 256]
            picked = (r[:, :, None], c[:, None, :])
            total = sums[picked].sum(axis=(1, 2))
            stats[start:start + 256] = total / np.maximum(counts[picked].sum(axis=(1, 2)), 1e-300)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(stats, [alpha, 1 - alpha])
    return mean, float(low), float(high)


def cluster_means(values) -> np.ndarray:
    """Per specification (row), the mean over the seeds that evaluated it: the cluster-level
    observations of :func:`cluster_t` and :func:`tost`."""
    m = np.asarray(values, dtype=float)
    return np.nanmean(m[:, None] if m.ndim == 1 else m, axis=1)


def _t_tail(mean: float, sd: float, n: int, shift: float, alternative: str) -> float:
    """One- or two-sided p of ``mean - shift`` against Student's t with ``n - 1`` degrees of
    freedom (``sd``: the observations' standard deviation); a degenerate sample (``sd == 0``)
    gives 0 or 1 by the side ``mean`` falls on."""
    from scipy.stats import t as student

    d = mean - shift
    if sd == 0 or n < 2:
        if alternative == "two-sided":
            return 1.0 if d == 0 else 0.0
        return 0.0 if (d > 0 if alternative == "greater" else d < 0) else 1.0
    stat = d / (sd / np.sqrt(n))
    if alternative == "greater":
        return float(student.sf(stat, n - 1))
    if alternative == "less":
        return float(student.cdf(stat, n - 1))
    return float(min(1.0, 2 * student.sf(abs(stat), n - 1)))


def cluster_t(diffs) -> float:
    """Two-sided p of a zero mean difference, a one-sample t test over the specifications'
    mean differences (:func:`cluster_means`: specifications, not (seed, specification) pairs,
    are the independent units); 1.0 where every difference is 0."""
    d = cluster_means(diffs)
    return _t_tail(float(d.mean()), float(d.std(ddof=1)) if len(d) > 1 else 0.0, len(d), 0.0, "two-sided")


def tost(diffs, margin: float = MARGIN) -> float:
    """The two one-sided tests (TOST) of equivalence within ``+-margin``: the larger of the p of
    ``mean <= -margin`` (against ``> -margin``) and of ``mean >= margin`` (against ``< margin``),
    t tests over the specifications' mean differences (:func:`cluster_means`). Small: the
    difference lies within the margin."""
    if margin <= 0:
        raise ValueError(f"equivalence margin must be positive, not {margin}")
    d = cluster_means(diffs)
    mean, sd = float(d.mean()), float(d.std(ddof=1)) if len(d) > 1 else 0.0
    return max(_t_tail(mean, sd, len(d), -margin, "greater"), _t_tail(mean, sd, len(d), margin, "less"))


def holm(pvalues) -> list[float]:
    """Holm's step-down adjusted p-values of one family, in the given order: the i-th smallest
    p times (m - i + 1), made monotone and capped at 1 (Holm 1979). ``None`` entries stay
    ``None`` and do not count in the family."""
    present = [(p, i) for i, p in enumerate(pvalues) if p is not None]
    out: list[float | None] = [None] * len(pvalues)
    m, running = len(present), 0.0
    for rank, (p, i) in enumerate(sorted(present)):
        running = max(running, min(1.0, (m - rank) * p))
        out[i] = running
    return out


def verdict(diff: float, p_holm: float | None, p_tost: float | None, margin: float = MARGIN,
            alpha: float = ALPHA) -> str:
    """What a paired comparison shows: ``higher`` / ``lower`` where the (Holm-adjusted) test
    of no difference rejects at ``alpha``, else ``equivalent within +-m`` where the TOST at the
    margin rejects, else ``inconclusive``."""
    if p_holm is not None and p_holm < alpha and diff != 0:
        return "higher" if diff > 0 else "lower"
    if p_tost is not None and p_tost < alpha:
        return f"equivalent within +-{margin:g}"
    return "inconclusive"


RARE = 5  # fewer specifications than this with a failure (or a success): the bootstrap is not used


def wilson_real(k: float, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Wilson score interval by its formula, for a count ``k`` that need not be whole (a
    pooled rate times the specifications)."""
    from scipy.stats import norm

    z = float(norm.ppf(1 - (1 - confidence) / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * np.sqrt(max(p * (1 - p), 0.0) / n + z * z / (4 * n * n))
    return float(max(centre - half, 0.0)), float(min(centre + half, 1.0))


def pooled_rate_interval(values) -> tuple[float, float] | None:
    """The 95% interval of a rate pooled over seeds from its specifications x seeds outcomes
    (0/1, ``NaN`` where missing): the cluster bootstrap (:func:`cluster_bootstrap`), except near
    0 or 1, where fewer than :data:`RARE` specifications have a failure (or a success) and a
    percentile bootstrap has too little to resample (at a rate of 1 it has no spread at all):
    there Wilson's interval with the specifications as the trials at the pooled rate, as for a
    single run, since repeating a specification adds no trial. None with fewer than two
    specifications."""
    m = np.asarray(values, dtype=float)
    m = m[:, None] if m.ndim == 1 else m
    n = m.shape[0]
    failing = int(np.sum(np.nanmin(m, axis=1) < 1))
    passing = int(np.sum(np.nanmax(m, axis=1) > 0))
    if n >= 1 and min(failing, passing) < RARE:
        return wilson_real(float(np.nansum(m) / np.sum(~np.isnan(m))) * n, n)
    _, low, high = cluster_bootstrap(m)
    return None if low is None else (low, high)
