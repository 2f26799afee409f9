"""Intervals over seeds (stochmotion.reports.intervals), checked against scipy's tests."""

from __future__ import annotations

import statistics

import pytest
from scipy import stats

from stochmotion.reports.intervals import mean_interval, welch


def test_the_welch_interval_matches_welch_s_test():
    a, b = [3.1, 3.6, 3.3, 3.9], [2.2, 2.9, 2.4]
    difference, low, high = welch(a, b)
    assert difference == pytest.approx(sum(a) / 4 - sum(b) / 3)
    test = stats.ttest_ind(a, b, equal_var=False)
    # The interval excludes 0 exactly when Welch's two-sided test rejects at 5 %.
    assert (low > 0) == (test.pvalue < 0.05)
    # At the interval's edge the t statistic is the 97.5 % quantile: shift b by the lower bound.
    edge = stats.ttest_ind(a, [x + low for x in b], equal_var=False)
    assert edge.pvalue == pytest.approx(0.05, rel=1e-6)
    assert low < difference < high


def test_a_welch_interval_needs_two_values_on_each_side():
    with pytest.raises(ValueError, match="2 values or more on each side, got 1 and 3"):
        welch([1.0], [1.0, 2.0, 3.0])
    assert welch([2.0, 2.0], [1.0, 1.0]) == (1.0, 1.0, 1.0)  # nothing varies: no width


def test_the_mean_interval_is_the_one_sample_t_interval():
    values = [5.9, 6.05, 5.98]
    low, high = mean_interval(values)
    expected = stats.t.interval(0.95, len(values) - 1, loc=statistics.fmean(values), scale=stats.sem(values))
    assert (low, high) == pytest.approx(expected)
    # Its edges are where the one-sample test rejects at exactly 5 %.
    assert stats.ttest_1samp(values, high).pvalue == pytest.approx(0.05, rel=1e-6)
    assert mean_interval([1.0]) is None
    narrower = mean_interval(values, level=0.5)
    assert low < narrower[0] < narrower[1] < high
