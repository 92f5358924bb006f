"""How well a node's timing held: periods, jitter, overruns, late inputs, ages, loop latency (pure).

Time is passed in (monotonic seconds), never read here. A node calls :meth:`TimingMonitor.period`
once per period with the period's nominal start, its actual start and the time its work was
done; :meth:`TimingMonitor.input_age` with the age (in periods) of the newest input it used;
:meth:`TimingMonitor.late` when an input had not arrived when the period needed it; and, on the
clock node, :meth:`TimingMonitor.latency` for each demand whose answering feedback arrived.

Definitions (the ``timing`` topic and ``summary.json`` use them):

* **period jitter**: ``|actual start - nominal start|`` of a period;
* **overrun**: a period whose work was not done before the next period was due
  (``finished > nominal + 1/rate``);
* **input age**: how many periods old the newest sample of an input was when used, from the
  ``step`` the messages carry (0 in lockstep: a step waits for its inputs);
* **loop latency**: from a demand being published to the feedback that answers it
  (the rig echoes the command's step) being received, on the clock node's own clock, so
  no clock synchronisation between hosts is assumed;
* **link delay** (the link emulator only): from a sample being received by the link to it
  being published on the far side, on the link's own clock; with the samples the link
  relayed, dropped (lost, the far side holds the previous one) and retransmitted.
"""

from __future__ import annotations

import math
import threading
from array import array
from dataclasses import dataclass

import numpy as np


class Histogram:
    """Durations (s) in 10 us bins up to 100 ms (one overflow bin): constant memory and a
    constant-cost quantile however long the test, exact mean and maximum."""

    BIN = 1e-5
    BINS = 10000

    def __init__(self) -> None:
        self.counts = array('q', bytes(8 * (self.BINS + 1)))
        self.count = 0
        self.total = 0.0
        self.maximum = 0.0

    def add(self, value: float) -> None:
        self.counts[min(self.BINS, int(value / self.BIN))] += 1
        self.count += 1
        self.total += value
        if value > self.maximum:
            self.maximum = value

    def mean(self) -> float:
        return self.total / self.count if self.count else 0.0

    def quantile(self, fraction: float) -> float:
        """Nearest-rank quantile, to the upper edge of its bin (the maximum if that is lower)."""
        return self.quantiles(fraction)[0]

    def quantiles(self, *fractions: float) -> tuple[float, ...]:
        """:meth:`quantile` of each of ``fractions``, over one cumulative sum of the bins."""
        if not self.count:
            return (0.0,) * len(fractions)
        ranks = [max(1, math.ceil(fraction * self.count)) for fraction in fractions]
        # numpy, not itertools: a report is read beside a running clock thread, and a C loop over the
        # 10,001 bins that holds the GIL for milliseconds would delay its period.
        indices = np.searchsorted(np.cumsum(np.frombuffer(self.counts, dtype=np.int64)), ranks).tolist()
        return tuple(min(self.maximum, (index + 1) * self.BIN) if index < self.BINS else self.maximum
                     for index in indices)


@dataclass(frozen=True)
class TimingReport:
    """The figures of a :class:`TimingMonitor` (milliseconds unless named otherwise)."""

    mode: str
    rate: float
    periods: int
    overruns: int
    period_jitter_mean_ms: float
    period_jitter_p99_ms: float
    period_jitter_max_ms: float
    late_samples: int
    input_age_mean_ms: float
    input_age_max_ms: float
    loop_latency_p50_ms: float
    loop_latency_p99_ms: float
    loop_latency_max_ms: float
    test_wall_time_s: float
    steps_per_second: float
    link_samples: int = 0
    link_dropped: int = 0
    link_retransmitted: int = 0
    link_delay_p50_ms: float = 0.0
    link_delay_p99_ms: float = 0.0
    link_delay_max_ms: float = 0.0
    rejected_samples: int = 0
    clamped_commands: int = 0

    @property
    def overrun_fraction(self) -> float:
        """Overruns over periods (0 before the first period)."""
        return self.overruns / self.periods if self.periods else 0.0


#: The fields of a report, as the ``rtht_msgs/Timing`` message names them.
TIMING_FIELDS = ('mode', 'rate', 'periods', 'overruns', 'period_jitter_mean_ms', 'period_jitter_p99_ms',
                 'period_jitter_max_ms', 'late_samples', 'input_age_mean_ms', 'input_age_max_ms',
                 'loop_latency_p50_ms', 'loop_latency_p99_ms', 'loop_latency_max_ms', 'test_wall_time_s',
                 'steps_per_second', 'link_samples', 'link_dropped', 'link_retransmitted', 'link_delay_p50_ms',
                 'link_delay_p99_ms', 'link_delay_max_ms', 'rejected_samples', 'clamped_commands')


class TimingMonitor:
    """Accumulates one node's timing figures; :meth:`report` summarises them."""

    def __init__(self, *, rate: float, mode: str) -> None:
        self.rate = rate
        self.period_s = 1.0 / rate
        self.mode = mode
        self.periods = 0
        self.overruns = 0
        self.late_samples = 0
        self._jitter = Histogram()
        self._latency = Histogram()
        self._link_delay = Histogram()
        self.link_dropped = 0
        self.link_retransmitted = 0
        self.rejected_samples = 0
        self.clamped_commands = 0
        self._age_sum = 0.0
        self._age_max = 0.0
        self._ages = 0
        self._first: float | None = None
        self._last: float | None = None
        # The step numbers of the periods that overran and of the steps that used a late input,
        # since the last take_steps() (the timing message carries them: the bag says which steps).
        self._steps_lock = threading.Lock()
        self._overrun_steps: list[int] = []
        self._late_steps: list[int] = []

    def period(self, *, nominal: float, started: float, finished: float, step: int | None = None) -> bool:
        """Record one period (monotonic s) of ``step``; return whether it overran."""
        if self._first is None:
            self._first = started
        self._last = finished
        self.periods += 1
        self._jitter.add(abs(started - nominal))
        overran = finished > nominal + self.period_s
        if overran:
            self.overruns += 1
            if step is not None:
                with self._steps_lock:
                    self._overrun_steps.append(step)
        return overran

    def take_steps(self) -> tuple[list[int], list[int]]:
        """The steps that overran and the steps that were late since the previous call (then forgotten)."""
        with self._steps_lock:
            overran, late = self._overrun_steps, self._late_steps
            self._overrun_steps, self._late_steps = [], []
        return overran, late

    def step_done(self, now: float) -> None:
        """Record a step with no schedule (lockstep): only the wall time from first to last step."""
        if self._first is None:
            self._first = now
        self._last = now
        self.periods += 1

    def input_age(self, periods: float) -> None:
        """The newest input used was ``periods`` periods old."""
        self._ages += 1
        self._age_sum += periods
        self._age_max = max(self._age_max, periods)

    def late(self, count: int = 1, *, step: int | None = None) -> None:
        """``count`` inputs of ``step`` were not the samples lockstep would have used."""
        self.late_samples += count
        if step is not None:
            with self._steps_lock:
                if not self._late_steps or self._late_steps[-1] != step:
                    self._late_steps.append(step)

    def latency(self, seconds: float) -> None:
        """One loop latency (demand published -> answering feedback received)."""
        self._latency.add(seconds)

    def link_sample(self, *, delay: float | None, retransmitted: bool = False) -> None:
        """The link relayed one sample with ``delay`` (s), or lost it (``delay`` None)."""
        if delay is None:
            self.link_dropped += 1
            return
        self._link_delay.add(delay)
        if retransmitted:
            self.link_retransmitted += 1

    @property
    def overrun_fraction(self) -> float:
        return self.overruns / self.periods if self.periods else 0.0

    def report(self) -> TimingReport:
        """The figures so far."""
        to_ms = 1e3
        latency_p50, latency_p99 = self._latency.quantiles(0.5, 0.99)
        link_p50, link_p99 = self._link_delay.quantiles(0.5, 0.99)
        wall = (self._last - self._first) if self._first is not None and self._last is not None else 0.0
        steps = max(self.periods - 1, 0)
        return TimingReport(
            mode=self.mode, rate=self.rate, periods=self.periods, overruns=self.overruns,
            period_jitter_mean_ms=to_ms * self._jitter.mean(),
            period_jitter_p99_ms=to_ms * self._jitter.quantile(0.99),
            period_jitter_max_ms=to_ms * self._jitter.maximum,
            late_samples=self.late_samples,
            input_age_mean_ms=to_ms * self.period_s * (self._age_sum / self._ages) if self._ages else 0.0,
            input_age_max_ms=to_ms * self.period_s * self._age_max,
            loop_latency_p50_ms=to_ms * latency_p50,
            loop_latency_p99_ms=to_ms * latency_p99,
            loop_latency_max_ms=to_ms * self._latency.maximum,
            test_wall_time_s=wall,
            steps_per_second=steps / wall if wall > 0.0 else 0.0,
            link_samples=self._link_delay.count + self.link_dropped,
            link_dropped=self.link_dropped,
            link_retransmitted=self.link_retransmitted,
            link_delay_p50_ms=to_ms * link_p50,
            link_delay_p99_ms=to_ms * link_p99,
            link_delay_max_ms=to_ms * self._link_delay.maximum,
            rejected_samples=self.rejected_samples,
            clamped_commands=self.clamped_commands,
        )


class PeriodSchedule:
    """Which periods are due at a time: period ``k`` is due at ``start + k / rate`` (pure).

    A wall-clock timer may fire late or skip; :meth:`due` tells how many periods must run
    now to keep the loop on the wall clock (catching up after a late tick), so a realtime
    test of N seconds takes N seconds whatever the timer did.
    """

    def __init__(self, *, rate: float, start: float) -> None:
        self.rate = rate
        self.start = start
        self.next_period = 0

    def nominal(self, period: int) -> float:
        """Nominal start (s) of ``period``."""
        return self.start + period / self.rate

    def due(self, now: float) -> int:
        """Periods due by ``now`` that have not run yet.

        A tick belongs to the period whose nominal start is nearest: a timer that fires a
        little before the nominal time (its clock and phase are not this schedule's) still
        runs that period, instead of leaving it to the next tick as a whole period late.
        """
        target = math.floor((now - self.start) * self.rate + 0.5) + 1
        return max(0, target - self.next_period)
