"""The clock thread's schedule, on an injected clock: absolute deadlines, late periods, refusals."""

from __future__ import annotations

import os
import sys

import pytest

from rtht_common.scheduler import ClockThread, Privileges, apply_privileges


class FakeClock:
    """A monotonic clock that advances only when slept on or when a period 'works'."""

    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        self.t += 1e-7  # a read costs a little: a spin loop terminates
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds


def _run(rate: float | None, work: dict[int, float], periods: int) -> list[tuple[int, float | None, float, float]]:
    clock = FakeClock()
    records = []

    def period(k: int) -> bool:
        clock.t += work.get(k, 1e-5)
        return k + 1 < periods

    thread = ClockThread(rate=rate, period=period, record=lambda *row: records.append(row),
                         now=clock.now, sleep=clock.sleep)
    thread.start_time = clock.t
    thread.run()
    return records


def test_periods_start_on_absolute_deadlines() -> None:
    records = _run(1000.0, {}, 50)
    assert len(records) == 50
    start = records[0][1]
    for k, nominal, started, _ in records:
        assert nominal == pytest.approx(start + k / 1000.0)
        assert 0.0 <= started - nominal < 1e-5  # spun to the deadline, not slept past it


def test_a_late_period_is_run_and_the_schedule_goes_on_without_drift() -> None:
    records = _run(1000.0, {10: 3.5e-3}, 30)  # period 10 works for 3.5 periods
    assert [k for k, *_ in records] == list(range(30))  # no period skipped
    late = [k for k, nominal, started, _ in records if started - nominal > 1e-4]
    assert late == [11, 12, 13]  # run back to back (2.5, 1.5, 0.5 ms late) until caught up
    k, nominal, started, _ = records[20]
    assert nominal == pytest.approx(records[0][1] + 0.020) and started - nominal < 1e-5  # back on schedule


def test_without_a_clock_the_periods_run_back_to_back() -> None:
    records = _run(None, {}, 20)
    assert len(records) == 20 and all(nominal is None for _, nominal, _, _ in records)


def test_refused_privileges_give_one_warning_line_each_and_the_run_goes_on(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_: object) -> None:
        raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    monkeypatch.setattr(os, 'sched_setaffinity', refuse)
    monkeypatch.setattr('rtht_common.scheduler._mlockall', refuse)
    warnings: list[str] = []
    granted = apply_privileges(Privileges(priority=80, cpu=1, lock_memory=True), warnings.append)
    assert granted == []
    assert len(warnings) == 3
    assert any('timing.priority=80 (SCHED_FIFO) refused' in line and 'normal priority' in line for line in warnings)
    assert any('timing.cpu=1 refused' in line for line in warnings)
    assert any('timing.lock_memory refused' in line for line in warnings)


def test_the_clock_thread_runs_its_periods_and_reports_a_refusal(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_: object) -> None:
        raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    warnings: list[str] = []
    seen: list[int] = []
    thread = ClockThread(rate=2000.0, period=lambda k: seen.append(k) or k < 9, warn=warnings.append,
                         privileges=Privileges(priority=10))
    thread.start()
    thread.join(5.0)
    assert seen == list(range(10)) and thread.error is None
    assert len(warnings) == 1 and 'SCHED_FIFO' in warnings[0]


@pytest.mark.skipif(not hasattr(os, 'SCHED_IDLE'), reason='SCHED_IDLE is Linux only')
def test_make_background_puts_the_calling_thread_alone_or_every_thread_of_the_process_under_sched_idle() -> None:
    """The calling thread only (its neighbours keep their policy); with ``process``, every thread, and the
    threads made afterwards inherit it (a child process, so that pytest itself stays as it is)."""
    import subprocess
    import sys
    import threading

    from rtht_common.scheduler import make_background

    seen: dict[str, int] = {}

    def worker() -> None:
        seen['granted'] = make_background()
        seen['policy'] = os.sched_getscheduler(0)

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert seen == {'granted': True, 'policy': os.SCHED_IDLE}
    assert os.sched_getscheduler(0) != os.SCHED_IDLE  # this thread is untouched
    script = ('import os, threading\n'
              'from rtht_common.scheduler import make_background\n'
              'before = threading.Thread(target=threading.Event().wait, daemon=True); before.start()\n'
              'assert make_background(process=True)\n'
              'policies = []\n'
              'after = threading.Thread(target=lambda: policies.append(os.sched_getscheduler(0))); after.start(); '
              'after.join()\n'
              'assert {os.sched_getscheduler(t) for t in (threading.get_native_id(), before.native_id)} '
              '== {os.SCHED_IDLE}\n'
              'assert policies == [os.SCHED_IDLE]\n')
    subprocess.run([sys.executable, '-c', script], check=True, timeout=60)


@pytest.mark.skipif(not hasattr(os, 'SCHED_IDLE'), reason='SCHED_IDLE is Linux only')
def test_make_normal_gives_an_idle_thread_its_normal_policy_back() -> None:
    """What an idle thread still has to write once the loop ended gets a core like any other thread."""
    import threading

    from rtht_common.scheduler import make_background, make_normal

    made_idle, release, seen = threading.Event(), threading.Event(), {}

    def worker() -> None:
        make_background()
        made_idle.set()
        release.wait(10.0)
        seen['policy'] = os.sched_getscheduler(0)

    thread = threading.Thread(target=worker)
    thread.start()
    assert made_idle.wait(10.0)
    assert thread.native_id is not None and os.sched_getscheduler(thread.native_id) == os.SCHED_IDLE
    make_normal(threads=[thread.native_id])
    release.set()
    thread.join()
    assert seen['policy'] == os.SCHED_OTHER


@pytest.mark.skipif(not hasattr(os, 'SCHED_IDLE'), reason='SCHED_IDLE is Linux only')
def test_make_normal_of_another_process_gives_each_of_its_idle_threads_the_normal_policy() -> None:
    """The composed process makes its idle publisher process normal: a process with no core cannot do it."""
    import subprocess
    import sys

    from rtht_common.scheduler import make_normal

    script = ('import sys, threading\n'
              'from rtht_common.scheduler import make_background\n'
              'threading.Thread(target=threading.Event().wait, daemon=True).start()\n'
              'assert make_background(process=True)\n'
              'print("idle", flush=True)\n'
              'sys.stdin.read()\n')
    child = subprocess.Popen([sys.executable, '-c', script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == 'idle'
        threads = [int(tid) for tid in os.listdir(f'/proc/{child.pid}/task')]
        assert len(threads) >= 2 and {os.sched_getscheduler(tid) for tid in threads} == {os.SCHED_IDLE}
        make_normal(process=child.pid)
        assert {os.sched_getscheduler(tid) for tid in threads} == {os.SCHED_OTHER}
    finally:
        child.communicate('', timeout=60)
    make_normal(process=child.pid)  # it has ended: nothing to do, no error


@pytest.mark.skipif(not hasattr(os, 'SCHED_IDLE'), reason='SCHED_IDLE is Linux only')
def test_background_work_beside_a_sched_fifo_thread_runs_at_the_lowest_sched_fifo_priority() -> None:
    """A background thread holding the GIL holds off the raised one until it gets a core: idle, while any
    normal thread of the host wants one; normal, whenever one takes its core. Granting SCHED_FIFO moves the
    idle threads to SCHED_FIFO 1, and background work made afterwards goes there too (a child process, so
    that pytest itself stays as it is)."""
    import subprocess

    script = ('import os, threading\n'
              'from rtht_common.scheduler import BACKGROUND_PRIORITY, Privileges, apply_privileges, make_background\n'
              'idle, raised, release = threading.Event(), threading.Event(), threading.Event()\n'
              'def writer():\n'
              '    assert make_background()\n'
              '    idle.set()\n'
              '    release.wait(30)\n'
              'granted = []\n'
              'def clock():\n'
              '    granted.extend(apply_privileges(Privileges(priority=2), lambda line: None))\n'
              '    raised.set()\n'
              '    release.wait(30)\n'
              'threads = [threading.Thread(target=writer)]; threads[0].start(); assert idle.wait(30)\n'
              'assert os.sched_getscheduler(threads[0].native_id) == os.SCHED_IDLE\n'
              'threads.append(threading.Thread(target=clock)); threads[1].start(); assert raised.wait(30)\n'
              'if not granted:\n'
              '    print("refused")\n'
              'else:\n'
              '    later = []\n'
              '    def fifo(tid): return os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority\n'
              '    def another():\n'
              '        later.extend([make_background(), *fifo(0)])\n'
              '    extra = threading.Thread(target=another); extra.start(); extra.join()\n'
              '    background = (os.SCHED_FIFO, BACKGROUND_PRIORITY)\n'
              '    print(fifo(threads[0].native_id) == background, later == [True, *background])\n'
              'release.set()\n'
              'for thread in threads: thread.join()\n')
    out = subprocess.run([sys.executable, '-c', script], check=True, timeout=60, capture_output=True, text=True).stdout
    if 'refused' in out:
        pytest.skip('SCHED_FIFO refused here (no CAP_SYS_NICE or rtprio limit)')
    assert out.split() == ['True', 'True']


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='thread names in /proc are Linux only')
def test_the_middlewares_receive_and_event_threads_are_raised_and_its_others_are_not() -> None:
    """Threads named as Fast DDS names its receive threads and its event thread get SCHED_FIFO, its
    shared-memory watchdog keeps the normal policy (a child process, so that pytest itself stays as it is)."""
    import subprocess

    script = ('import os, threading\n'
              'from rtht_common.scheduler import raise_middleware_threads\n'
              'release, named = threading.Event(), []\n'
              'def thread(name):\n'
              '    with open(f"/proc/self/task/{threading.get_native_id()}/comm", "w") as comm:\n'
              '        comm.write(name)\n'
              '    named.append(threading.get_native_id())\n'
              '    release.wait(30)\n'
              'threads = [threading.Thread(target=thread, args=(name,)) for name in '
              '("dds.shm.7415", "dds.udp.7411", "dds.ev.0", "dds.shm.wdog")]\n'
              'for each in threads: each.start()\n'
              'while len(named) < 4: pass\n'
              'raised = raise_middleware_threads(1)\n'
              'policies = sorted((open(f"/proc/self/task/{tid}/comm").read().strip(), os.sched_getscheduler(tid)) '
              'for tid in named)\n'
              'release.set()\n'
              'for each in threads: each.join()\n'
              'print(raised, [name for name, policy in policies if policy == os.SCHED_FIFO])\n')
    out = subprocess.run([sys.executable, '-c', script], check=True, timeout=60, capture_output=True, text=True).stdout
    if out.startswith('[] []'):
        pytest.skip('SCHED_FIFO refused here (no CAP_SYS_NICE or rtprio limit)')
    raised = "['dds.ev.0', 'dds.shm.7415', 'dds.udp.7411'"
    assert out.split('] ') == [raised, raised + ']\n']
