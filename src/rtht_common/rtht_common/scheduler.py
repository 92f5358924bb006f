"""The clock thread: periods on absolute deadlines, in a thread of its own (pure, no rclpy).

A real-time hybrid test runs one loop step per period. rclpy's timers fire from the
executor, after whatever callbacks are queued, with a p99 jitter of about a period on
these machines; this scheduler does what a real-time target does instead:

* **absolute deadlines**: period ``k`` is due at ``start + k / rate`` (never ``previous +
  1/rate``, so errors do not accumulate); the thread sleeps until ``spin`` seconds before
  the deadline (``time.sleep`` releases the GIL and the core), then spins on the monotonic
  clock to the deadline, because a sleep overshoots by 50-100 us on Linux; the spin is at
  most a fifth of the period (``SPIN_SHARE``), so it never holds more than a fifth of a core;
* **a late period is counted and the schedule goes on**: a period that starts after the
  next one was due (a stall, a GIL holder, a page fault) runs at once, and the periods that
  fell due meanwhile run back to back until the schedule has caught up. No period is
  skipped: each is one sample of the numerical integration, so the test keeps its number
  of steps and its duration; every period that finished after its successor was due is an
  overrun, with its number, in the timing figures (:class:`~rtht_common.timing.TimingMonitor`);
* **no clock** (``rate=None``, lockstep): the same periods as fast as they go;
* **the cyclic garbage collector is frozen and disabled** while the thread runs (its pauses
  are milliseconds long and come at unpredictable allocations; the loop makes no reference
  cycles, reference counting frees every message) and restored after;
* **the GIL**: Python hands the GIL to a waiting thread only every switch interval (5 ms by
  default): a publisher or executor thread running Python would then hold the clock thread
  off for up to 5 ms. The scheduler sets the interval to ``switch_interval`` (0.1 ms) while
  it runs, so a thread that wakes for its deadline gets the GIL within about 0.1 ms, inside
  the ``spin`` margin. What would hold the GIL for long runs elsewhere: the composed loop
  publishes to DDS from a process of its own (:mod:`rtht_bringup.loop_publisher`);
* **privileges** where the OS allows them, each optional: ``priority`` (SCHED_FIFO, 1-99,
  for the clock thread only), ``cpu`` (affinity of the clock thread to one core),
  ``lock_memory`` (``mlockall``: no page fault on the critical path). One warning line for
  each one refused (``warn``); the test runs on without it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import re
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

#: Default margin (s) spun before each deadline instead of slept: a sleep overshoots by 50-100 us.
SPIN = 200e-6
#: The spin's cap, as a share of the period: a spin holds a core, and at 4096 Hz the 0.2 ms margin (then
#: capped at half the period) took half a core that the recorder and the publisher needed on a 2-core
#: host (``bench/realtime.py``, 60 s: 1.96 of 2 cores used and 5.8 % overruns; with this cap 2.5 %).
SPIN_SHARE = 0.2
#: The GIL switch interval (s) while a clock thread runs (Python's default is 5 ms).
SWITCH_INTERVAL = 100e-6


@dataclass(frozen=True)
class Privileges:
    """What the clock thread asks of the OS (``timing.priority``, ``timing.cpu``, ``timing.lock_memory``)."""

    priority: int = 0  # SCHED_FIFO priority of the clock thread, 0: the normal scheduler
    cpu: int = -1  # the core the clock thread runs on, -1: any
    lock_memory: bool = False  # mlockall(MCL_CURRENT | MCL_FUTURE) for the process


def _mlockall() -> None:
    libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
    mcl_current, mcl_future = 1, 2
    if libc.mlockall(mcl_current | mcl_future) != 0:
        errno = ctypes.get_errno()
        raise OSError(errno, os.strerror(errno))


def apply_privileges(privileges: Privileges, warn: Callable[[str], None], *,
                     thread: str = 'the clock thread') -> list[str]:
    """Ask the OS for ``privileges`` for the *calling* thread (call it on the clock thread, or on the
    ``thread`` named in the warnings); return what was granted. A refusal is one ``warn`` line, and
    the test runs on without it."""
    granted = []
    if privileges.lock_memory:
        try:
            _mlockall()
            granted.append('memory locked')
        except OSError as error:
            warn(f'timing.lock_memory refused by the OS ({error.strerror or error}): running with pageable '
                 'memory (a page fault can delay a period)')
    if privileges.cpu >= 0:
        try:
            os.sched_setaffinity(0, {privileges.cpu})
            granted.append(f'cpu {privileges.cpu}')
        except (OSError, ValueError) as error:
            warn(f'timing.cpu={privileges.cpu} refused by the OS ({getattr(error, "strerror", None) or error}): '
                 f'{thread} runs on any core')
    if privileges.priority > 0:
        try:
            with _POLICIES:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(privileges.priority))
                _background_beside_fifo()  # no idle thread may hold the GIL this thread waits for
            granted.append(f'SCHED_FIFO {privileges.priority}')
        except (OSError, AttributeError) as error:
            warn(f'timing.priority={privileges.priority} (SCHED_FIFO) refused by the OS '
                 f'({getattr(error, "strerror", None) or error}; it needs CAP_SYS_NICE or an rtprio limit): '
                 f'{thread} runs at normal priority')
    return granted


#: Taken to change a policy that depends on the others of this process (:func:`make_background`, SCHED_FIFO).
_POLICIES = threading.Lock()
_RAISED = tuple(getattr(os, name) for name in ('SCHED_FIFO', 'SCHED_RR') if hasattr(os, name))


def _threads_of(process: int | str = 'self') -> list[int]:
    """The native ids of the threads of ``process`` (a pid; default this process) now ([] once it has ended)."""
    try:
        return [int(tid) for tid in os.listdir(f'/proc/{process}/task')]
    except OSError:
        return []


def make_normal(*, threads: list[int] | None = None, process: int | None = None) -> None:
    """Back to the normal policy (``SCHED_OTHER``): the threads ``threads`` (native ids; None: every thread
    of ``process``, a pid, default this process) that are idle. For work made idle beside a loop that has
    now ended: on a busy machine an idle thread may get no core at all, and what it still has to write must
    not wait for one (or be killed unwritten) -- nor for a core to run this call itself: another process
    (the composed one, for its publisher process) can make it normal."""
    _move_idle(threads if threads is not None else _threads_of('self' if process is None else process),
               [(os.SCHED_OTHER, 0)])


def _move_idle(threads: list[int], policies: list[tuple[int, int]]) -> None:
    """Each of ``threads`` (native ids) that is under ``SCHED_IDLE`` to the first of ``policies`` ((policy,
    priority)) the OS grants; a thread that has ended, or that the OS refuses every one, stays as it is."""
    idle = getattr(os, 'SCHED_IDLE', None)
    if idle is None:
        return
    for tid in threads:
        try:
            if os.sched_getscheduler(tid) != idle:
                continue
        except OSError:
            continue  # the thread has ended
        for policy, priority in policies:
            try:
                os.sched_setscheduler(tid, policy, os.sched_param(priority))
                break
            except OSError:
                continue


#: The ``SCHED_FIFO`` priority of background work in a process with a raised thread: the lowest, above every
#: normal thread of the host and below every thread of the loop (:func:`make_background`). A loop thread at
#: ``timing.priority`` 1 shares it, and waits for a batch insert that holds the core it wakes on (give it 2+).
BACKGROUND_PRIORITY = 1


def make_background(*, process: bool = False) -> bool:
    """Put the calling thread (``process``: every thread of this process, and so every thread it makes
    from now on, which inherit the policy) where work with slack and no deadline of its own runs beside a
    real-time loop -- a bag part's inserts, the composed loop's DDS publisher process:

    * **in a process with no raised thread, under** ``SCHED_IDLE``: it runs only on a core no normal thread
      wants, and a normal thread that wakes takes the core from it at once. At the normal policy such work
      shared a core with the clock thread whenever it woke (the part's batch every 50 ms showed as an overrun
      every 52 steps at 1 kHz, priority 0);
    * **in a process one of whose threads runs under** ``SCHED_FIFO`` **(or** ``SCHED_RR``), **under**
      ``SCHED_FIFO`` **at** :data:`BACKGROUND_PRIORITY`; granting a thread ``SCHED_FIFO`` moves the process's
      idle threads there too (:func:`apply_privileges`). The raised thread waits for the GIL whenever this one
      holds it, so this one must get a core as soon as it wants one: above every normal thread of the host,
      and below every thread of the loop, which take the core from it. Idle, it kept the GIL while any normal
      thread of the host wanted its core: beside two busy processes on two cores the two-site loop of ``rtht
      run --link --composed`` (the clock at 50, the reacting threads at 49) overran 48 % of its periods with
      a loop latency of hundreds of ms. Normal, a normal thread of another process could still take its core
      while it held the GIL: on a middling hour site A overran a median 0.63 % of its periods against 0.16 %
      at ``SCHED_FIFO`` 1 (five 20 s rounds, alternately; docs/real-time.md).

    False when the OS has no ``SCHED_IDLE`` (not Linux) or refused the policy, and the work runs at the
    normal policy.
    """
    idle = getattr(os, 'SCHED_IDLE', None)
    if idle is None:
        return False
    with _POLICIES:
        beside_fifo = any(_policy(tid) in _RAISED for tid in _threads_of())
        policy, priority = (os.SCHED_FIFO, BACKGROUND_PRIORITY) if beside_fifo else (idle, 0)
        for tid in _threads_of() if process else [0]:
            try:
                os.sched_setscheduler(tid, policy, os.sched_param(priority))
            except ProcessLookupError:
                continue  # a thread that ended since the listing
            except OSError:
                return False
    return True


def _background_beside_fifo() -> None:
    """Every idle thread of this process under ``SCHED_FIFO`` at :data:`BACKGROUND_PRIORITY`, for a thread of it
    just raised (:func:`make_background`); the normal policy where that is refused."""
    _move_idle(_threads_of(), [(os.SCHED_FIFO, BACKGROUND_PRIORITY), (os.SCHED_OTHER, 0)])


#: The middleware's threads on the loop's path: Fast DDS names its receive threads by transport and port
#: (``dds.shm.7415``, ``dds.udp.7411``) and its event thread ``dds.ev.0``; its others (the ``dds.shm.wdog``
#: watchdog, the async writer) keep the normal scheduler.
LOOP_PATH_THREADS = re.compile(r'dds\.(shm\.[0-9]+|udp\.[0-9]+|ev\.[0-9]+)')


def raise_middleware_threads(priority: int, *, names: re.Pattern[str] = LOOP_PATH_THREADS) -> list[str]:
    """Put this process's threads whose name matches ``names`` (the middleware's threads on the loop's
    path) under ``SCHED_FIFO`` ``priority``; return the names of those raised (none if the OS refuses).

    * **The receive threads**: a sample for a node's callback first wakes one of them (it hands the sample
      to the executor), then the executor thread: raising the executor thread alone left the first wake at
      the normal priority, queued behind any other thread of the host. In the two-site loop (``rtht run
      --link --composed``) on a slow hour of this project's 2-core host, raising them too cut the loop
      latency p50/p99 from 3.04-3.05/5.18-5.42 ms to 2.52-2.53/3.52-3.96 ms.
    * **The event thread** (heartbeats, acknowledgements, the writer's timed events): it takes the same
      writer's lock as a publication. On a slow hour a publication of the demand from site A's clock thread
      took 55-69 us on average but over 0.2 ms in 4-5 % of the periods (at most 1.8-4.2 ms), on CPU; site A
      overran in about half as many periods. With the event thread raised too (and the clock's spin off for
      two sites, :func:`rtht_bringup.launcher.two_sites_in_real_time`), three 20 s runs taken alternately on
      one hour overran 1.95, 0.88 and 0.52 % of the periods against 2.49, 1.37 and 2.18 %
      (docs/real-time.md).

    The threads exist once the node's participant does; those made later (none, in our nodes) are not
    raised.
    """
    raised = []
    for tid in _threads_of():
        try:
            with open(f'/proc/self/task/{tid}/comm') as comm:
                name = comm.read().strip()
        except OSError:
            continue  # a thread that ended since the listing
        if not names.fullmatch(name):
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:
            continue
        except OSError:
            break  # refused: the rest keep the normal scheduler too
        raised.append(name)
    return sorted(raised)


def _policy(tid: int) -> int | None:
    """The scheduling policy of thread ``tid`` of this process, None once it has ended."""
    try:
        return os.sched_getscheduler(tid)
    except OSError:
        return None


class ClockThread:
    """Runs ``period(k) -> bool`` for ``k = first, first + 1, ...`` on absolute deadlines until it
    returns False or :meth:`stop` is called.

    ``record(k, nominal, started, finished)`` is called after each period (monotonic s; the
    timing monitor's job); with ``rate=None`` there is no schedule and ``nominal`` is None.
    ``now`` and ``sleep`` are injectable for tests. The thread is a daemon: a process that
    exits does not wait for it (the nodes stop it on shutdown).
    """

    def __init__(self, *, rate: float | None, period: Callable[[int], bool],
                 record: Callable[[int, float | None, float, float], None] | None = None,
                 privileges: Privileges = Privileges(), warn: Callable[[str], None] = print,
                 first: int = 0, spin: float = SPIN, switch_interval: float = SWITCH_INTERVAL,
                 now: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 name: str = 'rtht-clock') -> None:
        if rate is not None and not rate > 0.0:
            raise ValueError(f'rate must be > 0 Hz or None (no clock), got {rate!r}')
        self.rate = rate
        self._period = period
        self._record = record
        self.privileges = privileges
        self._warn = warn
        self.first = first
        self.spin = min(spin, SPIN_SHARE / rate) if rate else spin
        self.switch_interval = switch_interval
        self._now = now
        self._sleep = sleep
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._main, name=name, daemon=True)
        self.start_time: float | None = None
        self.periods_run = 0
        self.granted: list[str] = []
        self.error: BaseException | None = None

    def start(self, start_time: float | None = None) -> None:
        """Start the thread; period ``first`` is due at ``start_time`` (default: now)."""
        self.start_time = self._now() if start_time is None else start_time
        self._thread.start()

    def stop(self, timeout: float | None = 5.0) -> None:
        """Ask the thread to stop after its current period and wait for it (not from the thread itself)."""
        self._stopping.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def nominal(self, k: int) -> float | None:
        """Deadline (monotonic s) of period ``k`` (None without a clock)."""
        if self.rate is None or self.start_time is None:
            return None
        return self.start_time + (k - self.first) / self.rate

    def wait_until(self, deadline: float) -> None:
        """Sleep until ``spin`` before ``deadline``, then spin to it."""
        remaining = deadline - self._now() - self.spin
        if remaining > 0.0:
            self._sleep(remaining)
        while self._now() < deadline:
            pass

    def run(self) -> None:
        """The schedule itself, on the calling thread (what the thread runs; tests call it directly)."""
        k = self.first
        while not self._stopping.is_set():
            nominal = self.nominal(k)
            if nominal is not None:
                self.wait_until(nominal)
            started = self._now()
            go_on = self._period(k)
            finished = self._now()
            self.periods_run += 1
            if self._record is not None:
                self._record(k, nominal, started, finished)
            if not go_on:
                return
            k += 1

    def _main(self) -> None:
        self.granted = apply_privileges(self.privileges, self._warn)
        switch_interval = sys.getswitchinterval()
        frozen = gc.isenabled()
        if frozen:
            gc.freeze()
            gc.disable()
        sys.setswitchinterval(self.switch_interval)
        try:
            self.run()
        except BaseException as error:  # noqa: BLE001 - kept for the owner to report, never lost in a thread
            self.error = error
        finally:
            sys.setswitchinterval(switch_interval)
            if frozen:
                gc.enable()
                gc.unfreeze()
