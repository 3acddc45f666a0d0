"""A satisfaction rate beside its 95% Wilson score interval, as the commands print it
(``0.516 [0.45, 0.58]``); ``reports.stats`` draws the same interval in the report."""

from __future__ import annotations

CONFIDENCE = 0.95


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` > 0 trials."""
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def with_interval(rate: float, n: int, digits: int = 3) -> str:
    """``rate`` of ``n`` specifications and its interval: ``0.516 [0.45, 0.58]``; the bare
    rate where it is no whole count of ``n`` (a mean over seeds, say)."""
    k = round(rate * n) if n else 0
    if not n or abs(k - rate * n) > 1e-6 * n or not 0 <= k <= n:
        return f"{rate:.{digits}f}"
    low, high = wilson(k, n)
    return f"{rate:.{digits}f} [{low:.2f}, {high:.2f}]"
