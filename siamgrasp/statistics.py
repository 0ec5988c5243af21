"""Intervals a researcher reads: across seeds from the t distribution, per run Wilson's.

`t_interval`: the mean of n per-seed figures and a two-sided interval
mean +- t_{1 - a/2, n-1} s / sqrt(n) (at n = 3 and 95 % the quantile is 4.30, not 1.96).
`wilson_interval`: a binomial rate's interval from k successes in n trials (one run's
evaluation), which stays inside [0, 1] and is sensible at 0 % and 100 %.
"""

import math

import numpy as np
from scipy.stats import binomtest, t

CONFIDENCE = 0.95  # every interval the project reports


def t_interval(values: list[float], confidence: float = CONFIDENCE) -> dict:
    """{"mean", "low", "high", "n", "t"}; with one value the interval is the value itself."""
    n = len(values)
    mean = float(np.mean(values))
    if n < 2:
        return {"mean": mean, "low": mean, "high": mean, "n": n, "t": None}
    quantile = float(t.ppf(0.5 + confidence / 2, n - 1))
    half = quantile * float(np.std(values, ddof=1)) / math.sqrt(n)
    return {"mean": mean, "low": mean - half, "high": mean + half, "n": n, "t": quantile}


def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> list[float]:
    """[low, high] of the Wilson score interval for `successes` out of `trials`."""
    if trials <= 0:
        return [0.0, 1.0]
    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence, method="wilson")
    return [max(0.0, float(ci.low)), min(1.0, float(ci.high))]
