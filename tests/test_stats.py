"""reports.stats against closed forms: the Wilson score interval by its formula, McNemar's
exact test as the two-sided binomial tail summed by hand, and the paired bootstrap interval on
constructed pairs (it holds the true difference, is reproducible and about as wide as the
normal approximation); the cluster bootstrap on seeds that are copies of one run (the single
run's interval, not a narrower one) and on seeds that differ; Holm on textbook p-values; the
TOST on constructed differences inside and outside the margin; the verdict on four cases."""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest

from scipy.stats import ttest_1samp

from reports.stats import (cluster_bootstrap, cluster_t, holm, mcnemar_exact, paired_bootstrap, pooled_rate_interval,
                           successes, tost, verdict, wilson)

Z = NormalDist().inv_cdf(0.975)


def wilson_by_hand(k: int, n: int) -> tuple[float, float]:
    p = k / n
    centre = (p + Z * Z / (2 * n)) / (1 + Z * Z / n)
    half = Z / (1 + Z * Z / n) * math.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n))
    return centre - half, centre + half


@pytest.mark.parametrize("k, n", [(8, 10), (0, 10), (10, 10), (1, 3), (18, 20), (117, 256)])
def test_wilson_is_the_closed_form(k, n) -> None:
    assert wilson(k, n) == pytest.approx(wilson_by_hand(k, n), abs=1e-12)


def test_wilson_of_8_in_10_by_its_numbers() -> None:
    low, high = wilson(8, 10)
    assert (round(low, 4), round(high, 4)) == (0.4902, 0.9433)  # the textbook values
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == pytest.approx(1.0)
    assert wilson(None, 10) is None and wilson(0, 0) is None


def test_successes_is_the_count_only_where_the_rate_is_one() -> None:
    assert successes(0.6, 20) == 12 and successes(0.0, 5) == 0 and successes(1.0, 7) == 7
    assert successes(2 / 3, 3) == 2  # float rounding of k / n is still k
    assert successes(0.6, 4) is None  # 2.4 specifications: not a count over 4
    assert successes(None, 4) is None and successes(0.5, None) is None and successes(0.5, 0) is None


def binomial_two_sided(b: int, c: int) -> float:
    n, k = b + c, min(b, c)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)


@pytest.mark.parametrize("b, c", [(2, 9), (9, 2), (0, 6), (5, 5), (3, 4), (10, 30), (1, 0)])
def test_mcnemar_exact_is_the_two_sided_binomial_on_the_discordant_pairs(b, c) -> None:
    assert mcnemar_exact(b, c) == pytest.approx(binomial_two_sided(b, c), rel=1e-12)


def test_mcnemar_on_a_constructed_paired_case() -> None:
    # 40 specs: 20 both satisfied, 9 neither, b = 2 only by the first, c = 9 only by the second
    first = [1] * 20 + [0] * 9 + [1] * 2 + [0] * 9
    second = [1] * 20 + [0] * 9 + [0] * 2 + [1] * 9
    b = sum(x and not y for x, y in zip(first, second))
    c = sum(y and not x for x, y in zip(first, second))
    assert (b, c) == (2, 9)
    assert mcnemar_exact(b, c) == pytest.approx(2 * (1 + 11 + 55) / 2 ** 11)
    assert mcnemar_exact(0, 0) == 1.0 and mcnemar_exact(4, 4) == 1.0


def pairs(both: int, only_x: int, only_y: int, neither: int, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Paired 0/1 outcomes with exactly these counts, shuffled."""
    x = np.array([1] * both + [1] * only_x + [0] * only_y + [0] * neither)
    y = np.array([1] * both + [0] * only_x + [1] * only_y + [0] * neither)
    order = np.random.default_rng(seed).permutation(len(x))
    return x[order], y[order]


def test_paired_bootstrap_holds_the_true_difference_and_is_reproducible() -> None:
    x, y = pairs(both=180, only_x=20, only_y=60, neither=140)  # rates 0.5 and 0.6: difference 0.1
    diff, low, high = paired_bootstrap(x, y)
    assert diff == pytest.approx(0.1)
    assert low < 0.1 < high and low > 0  # 60 against 20 discordant pairs: clearly above 0
    assert paired_bootstrap(x, y) == (diff, low, high)  # seeded: the same interval every time
    se = np.std(y - x, ddof=1) / np.sqrt(len(x))
    assert high - low == pytest.approx(2 * Z * se, rel=0.15)  # about the normal approximation's width
    other = paired_bootstrap(x, y, seed=1)
    assert other[0] == diff and other[1] < 0.1 < other[2]  # another seed: other draws, the same story


def test_paired_bootstrap_covers_the_true_difference_about_95_percent_of_the_time() -> None:
    # samples of a known joint law: P(x=1) = 0.5, P(y=1) = 0.6, true difference 0.1
    gen, hits = np.random.default_rng(7), 0
    for _ in range(200):
        u = gen.random(200)
        x, y = u < 0.5, (u < 0.45) | ((u >= 0.5) & (u < 0.65))
        _, low, high = paired_bootstrap(x, y, resamples=999)
        hits += low < 0.1 < high
    assert 0.9 <= hits / 200 <= 0.99


def test_paired_bootstrap_pairs_and_edge_cases() -> None:
    x, y = [1, 0, 1, 0, 1, 1, 0, 0], [1, 0, 1, 0, 1, 1, 0, 0]
    assert paired_bootstrap(x, y) == (0.0, 0.0, 0.0)  # no discordant pair: no spread
    shifted = [1, 1, 1, 1, 1, 1, 1, 1], [0, 0, 0, 0, 0, 0, 0, 0]
    assert paired_bootstrap(*shifted) == (-1.0, -1.0, -1.0)
    assert paired_bootstrap([1], [0]) == (-1.0, None, None)
    # pairing matters: the same marginals, paired tightly, give a narrower interval
    a = np.array([1] * 30 + [0] * 30)
    b_tight = np.array([1] * 30 + [1] * 6 + [0] * 24)  # differs on 6 pairs
    b_loose = np.array([1] * 6 + [0] * 24 + [1] * 30)  # differs on 54 pairs, same rates
    tight, loose = paired_bootstrap(a, b_tight), paired_bootstrap(a, b_loose)
    assert tight[0] == loose[0] == pytest.approx(0.1)
    assert tight[2] - tight[1] < (loose[2] - loose[1]) / 2
    with pytest.raises(ValueError, match="one length"):
        paired_bootstrap([1, 0], [1])
    with pytest.raises(ValueError, match="no paired"):
        paired_bootstrap([], [])


def test_cluster_bootstrap_of_identical_seed_copies_is_the_single_seed_interval() -> None:
    x, y = pairs(both=100, only_x=15, only_y=35, neither=106)  # 256 specifications, one seed
    single = cluster_bootstrap(y - x)
    for seeds in (2, 3, 5):  # the same run repeated: two-way resampling from three seeds on
        copies = np.repeat((y - x)[:, None], seeds, axis=1)
        assert cluster_bootstrap(copies) == single  # exactly: repeats add no information
    naive = paired_bootstrap(np.tile(x, 2), np.tile(y, 2))  # the copies as 512 independent pairs
    assert naive[0] == single[0] == pytest.approx(20 / 256)
    # treating the copies as independent trials makes the interval narrower, by about sqrt(2)
    assert (single[2] - single[1]) / (naive[2] - naive[1]) == pytest.approx(np.sqrt(2), rel=0.12)
    rate = cluster_bootstrap(np.repeat(y[:, None], 2, axis=1))
    assert rate == cluster_bootstrap(y) and rate[1] < y.mean() < rate[2]


def test_cluster_bootstrap_resamples_seeds_from_three_on_and_skips_missing_values() -> None:
    # every specification alike, the seeds differing: resampling specifications shows no spread,
    # resampling three seeds does: a mean of 3 draws from {0.2, 0.5, 0.8} is 0.2 with chance 1/27
    # (above 2.5%), so the interval is [0.2, 0.8]
    m = np.tile([0.2, 0.5, 0.8], (50, 1))
    assert cluster_bootstrap(m) == pytest.approx((0.5, 0.2, 0.8))
    assert cluster_bootstrap(m[:, :2]) == pytest.approx((0.35, 0.35, 0.35))  # two seeds: specs only
    gaps = np.array([[1.0, np.nan], [0.0, 0.0], [1.0, 1.0], [np.nan, 0.0]])
    assert cluster_bootstrap(gaps)[0] == pytest.approx(3 / 6)  # the mean over the values present
    assert cluster_bootstrap([1.0]) == (1.0, None, None)
    with pytest.raises(ValueError, match="at least one"):
        cluster_bootstrap([[np.nan, np.nan], [1.0, 0.0]])


def test_holm_on_known_p_values() -> None:
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1: 0.02, 0.03, 0.06, 0.04 -> monotone 0.06
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.5, 0.6]) == pytest.approx([1.0, 1.0])  # capped at 1
    assert holm([0.02]) == [0.02] and holm([]) == []
    assert holm([0.01, None, 0.02]) == pytest.approx([0.02, None, 0.02])  # None is not in the family


def diffs(minus: int, plus: int, zero: int) -> np.ndarray:
    return np.array([-1.0] * minus + [1.0] * plus + [0.0] * zero)


def test_tost_is_the_larger_one_sided_t_test_and_tells_inside_from_outside_the_margin() -> None:
    inside = diffs(20, 20, 360)  # mean 0, 400 specifications: inside +-0.05
    outside = diffs(10, 50, 340)  # mean +0.1: outside
    for d in (inside, outside, diffs(5, 5, 90)):
        expected = max(ttest_1samp(d, -0.05, alternative="greater").pvalue,
                       ttest_1samp(d, 0.05, alternative="less").pvalue)
        assert tost(d) == pytest.approx(expected, rel=1e-9)
    assert tost(inside) < 0.01 and tost(outside) > 0.5
    assert tost(diffs(5, 5, 90)) > 0.05  # mean 0 on 100 specifications: too few to show it
    assert tost(inside, margin=0.01) > 0.05  # a tighter margin is not shown
    seeds = np.stack([inside, inside], axis=1)  # seeds as copies: specifications are the unit
    assert tost(seeds) == pytest.approx(tost(inside)) and cluster_t(seeds) == pytest.approx(cluster_t(inside))
    assert cluster_t(outside) == pytest.approx(ttest_1samp(outside, 0.0).pvalue, rel=1e-9)
    assert cluster_t(diffs(0, 0, 10)) == 1.0
    with pytest.raises(ValueError, match="margin"):
        tost(inside, margin=0)


def test_verdict_on_four_constructed_cases() -> None:
    cases = {"higher": diffs(10, 50, 340), "lower": diffs(50, 10, 340),
             "equivalent within +-0.05": diffs(20, 20, 360), "inconclusive": diffs(3, 6, 21)}
    for expected, d in cases.items():
        assert verdict(float(d.mean()), cluster_t(d), tost(d)) == expected
    assert verdict(0.02, 0.2, 0.01, margin=0.03) == "equivalent within +-0.03"
    assert verdict(0.0, None, None) == "inconclusive"


def test_a_pooled_rate_of_one_gets_the_interval_of_its_specifications_not_a_point() -> None:
    ones = np.ones((72, 2))  # every specification satisfied by both seeds
    assert cluster_bootstrap(ones)[1:] == (1.0, 1.0)  # the percentile bootstrap has no spread here
    assert pooled_rate_interval(ones) == pytest.approx(wilson_by_hand(72, 72))  # 72 trials, not 144
    assert pooled_rate_interval(np.zeros((10, 3))) == pytest.approx(wilson_by_hand(0, 10))
    one_miss = np.ones((72, 2))
    one_miss[5, 1] = 0  # one seed fails one specification: too rare for the percentile bootstrap
    low, high = pooled_rate_interval(one_miss)  # Wilson at the pooled rate over the 72 specifications
    p = 143 / 144
    centre = (p + Z * Z / 144) / (1 + Z * Z / 72)
    half = Z / (1 + Z * Z / 72) * math.sqrt(p * (1 - p) / 72 + Z * Z / (4 * 72 * 72))
    assert (low, high) == pytest.approx((centre - half, centre + half))
    assert low < cluster_bootstrap(one_miss)[1]  # wider than the bootstrap's 0.98
    x = pairs(both=100, only_x=15, only_y=35, neither=106)[1]
    assert pooled_rate_interval(np.stack([x, x], axis=1)) == cluster_bootstrap(x)[1:]
