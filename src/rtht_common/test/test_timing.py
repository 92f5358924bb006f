"""Timing figures and the wall-clock schedule (pure; time is passed in)."""

from __future__ import annotations

import math
from array import array

import pytest

from rtht_common.timing import Histogram, PeriodSchedule, TimingMonitor


def test_an_overrun_is_a_period_whose_work_ends_after_the_next_is_due() -> None:
    monitor = TimingMonitor(rate=1000.0, mode='realtime')
    assert not monitor.period(nominal=0.0, started=0.0002, finished=0.0009)
    assert not monitor.period(nominal=0.001, started=0.0015, finished=0.002)  # exactly at the next tick: in time
    assert monitor.period(nominal=0.002, started=0.0021, finished=0.00301)
    report = monitor.report()
    assert report.periods == 3 and report.overruns == 1
    assert report.overrun_fraction == pytest.approx(1 / 3)
    assert report.period_jitter_max_ms == pytest.approx(0.5)
    assert report.period_jitter_mean_ms == pytest.approx((0.2 + 0.5 + 0.1) / 3)
    # Wall time from the first period's start to the last one's end.
    assert report.test_wall_time_s == pytest.approx(0.00301 - 0.0002)
    assert report.steps_per_second == pytest.approx(2 / (0.00301 - 0.0002))


def test_latency_ages_and_late_samples() -> None:
    monitor = TimingMonitor(rate=1000.0, mode='realtime')
    for value in range(1, 101):
        monitor.latency(value * 1e-4)  # 0.1 .. 10 ms
    monitor.input_age(2)
    monitor.input_age(4)
    monitor.late(3)
    report = monitor.report()
    # Quantiles to the 10 us bins of the histogram (constant memory for any test length).
    assert report.loop_latency_p50_ms == pytest.approx(5.0, abs=0.011)
    assert report.loop_latency_p99_ms == pytest.approx(9.9, abs=0.011)
    assert report.loop_latency_max_ms == pytest.approx(10.0)
    assert report.input_age_mean_ms == pytest.approx(3.0) and report.input_age_max_ms == pytest.approx(4.0)
    assert report.late_samples == 3


def percentile(values: array, fraction: float) -> float:
    """Reference: the nearest-rank quantile of ``values`` from a full sort (0 for none)."""
    if not values:
        return 0.0
    ordered = sorted(values)
    return float(ordered[min(len(ordered) - 1, max(0, math.ceil(fraction * len(ordered)) - 1))])


def test_nearest_rank_percentile_and_the_histogram_agree() -> None:
    assert percentile(array('d'), 0.99) == 0.0
    assert percentile(array('d', [3.0, 1.0, 2.0]), 0.5) == 2.0
    assert percentile(array('d', range(1, 1001)), 0.99) == 990.0
    values = array('d', (0.0001 * ((7 * k) % 997) for k in range(5000)))  # 0 .. 99.6 ms
    histogram = Histogram()
    for value in values:
        histogram.add(value)
    for fraction in (0.5, 0.9, 0.99):
        assert histogram.quantile(fraction) == pytest.approx(percentile(values, fraction), abs=1.01 * Histogram.BIN)
    assert histogram.maximum == max(values) and histogram.mean() == pytest.approx(sum(values) / len(values))
    histogram.add(5.0)  # beyond the last bin: the overflow bin reports the maximum
    assert histogram.quantile(1.0) == 5.0


def test_the_schedule_catches_up_after_a_late_tick() -> None:
    """Periods due at start + k/rate (a tick counts for the nearest period): a late tick runs every
    period missed, so the loop keeps the wall clock."""
    schedule = PeriodSchedule(rate=1000.0, start=10.0)
    assert schedule.due(10.0) == 1  # period 0 is due at the start
    schedule.next_period = 1
    assert schedule.due(10.0004) == 0
    assert schedule.due(10.0008) == 1  # 0.2 ms early for period 1: it runs now
    assert schedule.due(10.0044) == 4  # periods 1, 2, 3, 4
    schedule.next_period = 5
    assert schedule.due(10.0044) == 0
    assert schedule.nominal(5) == pytest.approx(10.005)


def test_lockstep_steps_give_the_wall_time_and_rate() -> None:
    monitor = TimingMonitor(rate=1000.0, mode='lockstep')
    for step in range(11):
        monitor.step_done(2.0 + 0.002 * step)
    report = monitor.report()
    assert report.periods == 11 and report.overruns == 0
    assert report.test_wall_time_s == pytest.approx(0.02) and report.steps_per_second == pytest.approx(500.0)
