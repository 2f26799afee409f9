"""Confidence intervals over seeds, shared by every report that gives a verdict.

`mean_interval` is the Student-t interval of one cell's mean over its seeds (the position
protocol's cells); `welch` the Welch interval of the difference of two cells' means, with
Welch-Satterthwaite degrees of freedom (the claims and the capacity comparison). Both at
`LEVEL` unless told otherwise.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence

LEVEL = 0.95


def mean_interval(values: Sequence[float], level: float = LEVEL) -> tuple[float, float] | None:
    """The Student-t interval (n - 1 degrees of freedom) of the mean of `values`; None for n < 2.

    `welch` is the two-sample interval of a difference; this is its one-sample form.
    """
    if len(values) < 2:
        return None
    from scipy import stats

    mean, n = statistics.fmean(values), len(values)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * statistics.stdev(values) / math.sqrt(n)
    return mean - half, mean + half


def welch(a: Sequence[float], b: Sequence[float], level: float = LEVEL) -> tuple[float, float, float]:
    """(mean(a) - mean(b), low, high): the Welch interval of the difference of two means.

    Both samples need 2 values or more. Where neither varies, the interval is the difference itself.
    """
    if len(a) < 2 or len(b) < 2:
        raise ValueError(f"a Welch interval needs 2 values or more on each side, got {len(a)} and {len(b)}")
    from scipy import stats

    na, nb = len(a), len(b)
    mean_a, mean_b = sum(a) / na, sum(b) / nb
    var_a = sum((x - mean_a) ** 2 for x in a) / (na - 1)
    var_b = sum((x - mean_b) ** 2 for x in b) / (nb - 1)
    se2 = var_a / na + var_b / nb
    difference = mean_a - mean_b
    if se2 == 0:
        return difference, difference, difference
    df = se2**2 / ((var_a / na) ** 2 / (na - 1) + (var_b / nb) ** 2 / (nb - 1))
    half = float(stats.t.ppf(0.5 + level / 2, df)) * math.sqrt(se2)
    return difference, difference - half, difference + half
