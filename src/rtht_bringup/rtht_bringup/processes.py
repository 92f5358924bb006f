"""Process supervision for ``rtht run``: the nodes' processes, how their exit is believed, how they stop.

Each node runs in a process of its own (:class:`NodeProcess`: its exit seen through a pidfd, or as
soon as ``/proc`` shows its main thread gone, and believed only if ``/proc`` agrees), started behind
:func:`orphan_guard` so that none outlives ``rtht run``; :func:`stop_writing` ends them once the test
has ended, for as long as their parts of the bag still grow; :func:`wait_while_recording` waits for a
recorder that writes its backlog.
"""

from __future__ import annotations

import functools
import os
import select
import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def orphan_guard() -> list[str]:
    """Command prefix that starts a node with SIGINT at its default and ends the node with SIGINT
    when ``rtht run`` dies (``kill -9``, a test harness's timeout), so no orphan goes on publishing
    into the next test.

    ``env --default-signal=INT`` (GNU coreutils 8.31+): an ignored SIGINT is inherited through
    ``exec``, and ``rtht run`` started as a script's background job (or by a harness that ignores
    SIGINT) would start nodes deaf to the SIGINT that stops them until their own handler is in
    place, so a test stopped early waited out the launcher's grace periods. ``setpriv --pdeathsig``
    (util-linux) sets the parent-death signal and execs the node; SIGINT is the clean path (the
    recorder closes its bag, the rig holds safe). Where either tool is missing the nodes start
    without it, as before.
    """
    return [*_default_sigint(), *_pdeathsig()]


@functools.cache
def _default_sigint() -> tuple[str, ...]:
    tool = shutil.which('env')
    if tool is None:
        return ()
    try:
        works = subprocess.run([tool, '--default-signal=INT', 'true'], capture_output=True, timeout=10.0,
                               check=False).returncode == 0
    except (OSError, subprocess.SubprocessError):
        works = False
    return (tool, '--default-signal=INT') if works else ()


def _pdeathsig() -> tuple[str, ...]:
    setpriv = shutil.which('setpriv')
    return (setpriv, '--pdeathsig', 'INT') if setpriv else ()


def tail(path: Path, lines: int = 15) -> str:
    try:
        text = path.read_text(errors='replace').splitlines()
    except OSError:
        return '(no log)'
    return '\n'.join('    ' + line for line in text[-lines:])


#: ``exit_code`` among :func:`_proc_fields` (field 52 of ``/proc/<pid>/stat``, the first two dropped).
EXIT_CODE_FIELD = 49


def _proc_fields(pid: int) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command's name (the state first), None: no such process."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    return stat[stat.rindex(')') + 2:].split()


def _proc_stat(pid: int) -> tuple[str, str] | None:
    """(state, start time in clock ticks) of process ``pid`` from ``/proc`` (None: no such process).
    The start time tells one process from a later one that carries the same pid."""
    fields = _proc_fields(pid)
    return None if fields is None else (fields[0], fields[19])


class NodeProcess(subprocess.Popen[bytes]):
    """A node's process whose exit is seen through a pidfd (Linux 5.4+; elsewhere as ``Popen``).

    ``poll()`` and ``wait()`` then answer for this process only: they reap it with
    ``waitid(P_PIDFD)`` once the pidfd says it has exited, never by its pid, which another process
    can carry by then (on this project's hosts ``pid_max`` is 32768, and one full test run goes
    through it: every thread of every node takes a pid). ``poll()`` also gives the code of a process
    whose main thread has ended while its last thread has yet to (:meth:`_exiting`), unreaped.

    An exit is believed only if ``/proc`` agrees: in full-suite CI, ``poll()`` reported the recorder
    of a running test "killed by SIGKILL" while that very process (the same start time) went on,
    logged, closed its bag and exited 0 a quarter of a minute later, and the kernel's signal
    tracepoints showed no SIGKILL sent to it. Such a report goes to ``on_anomaly`` (the launcher
    writes it to ``logs/launcher.log``) and the process is watched on.
    """

    def __init__(self, *args: Any, on_anomaly: Callable[[str], None] | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._on_anomaly = on_anomaly
        self._started = _proc_stat(self.pid)
        self._pidfd: int | None = None
        self._pidfd_inode = 0
        self._how = ''  # the pidfd wait that gave the last exit code, if it did (for a note that it was not believed)
        self._open_pidfd()

    def _open_pidfd(self) -> None:
        try:
            self._pidfd = os.pidfd_open(self.pid)
            self._pidfd_inode = os.fstat(self._pidfd).st_ino
        except (AttributeError, OSError):  # not Linux, or a kernel before 5.3
            self._pidfd = None

    def _still_running(self) -> bool:
        """Whether this very process is still there and not a zombie (``/proc``, by start time)."""
        now = _proc_stat(self.pid)
        return (self._started is not None and now is not None and now[1] == self._started[1]
                and now[0] not in ('Z', 'X'))

    def _anomaly(self, text: str) -> None:
        if self._on_anomaly is not None:
            command = ' '.join(map(str, self.args)) if isinstance(self.args, (list, tuple)) else str(self.args)
            self._on_anomaly(f'pid {self.pid} ({command}): {text}')

    def poll(self) -> int | None:
        if self.returncode is not None:
            return self.returncode
        code = super().poll() if self._pidfd is None else self._reap(0.0)
        code = self._believed(code)
        return code if code is not None else self._exiting()

    def _exiting(self) -> int | None:
        """The exit code of this process while it is being torn down, from ``/proc``: its main thread is a
        zombie (a node spins there, so the node is over) and ``exit_code`` says how it ended; None while the
        main thread runs. The process is reaped later, by :meth:`wait`, once its last thread has gone.

        A process is whole gone, and its pidfd readable, only once every thread has ended, and a thread at the
        lowest scheduling weight needs a core for that like any other: beside two busy processes on two cores,
        a rig_sim killed mid-test kept its bag part's thread for 2-3 s, the numerical node aborted first on its
        silence (``timing.max_input_age``), and the run ended naming that abort instead of the kill."""
        fields = _proc_fields(self.pid)
        if fields is None or fields[0] != 'Z' or self._started is None or fields[19] != self._started[1]:
            return None
        try:  # field 52, exit_code (Linux 3.5+), as waitpid() gives it
            return os.waitstatus_to_exitcode(int(fields[EXIT_CODE_FIELD]))
        except (IndexError, ValueError):  # an older kernel: wait for the whole exit
            return None

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            if self.returncode is not None:
                return self.returncode
            if self._pidfd is None:
                code = self._believed(super().wait(remaining))
            else:
                code = self._believed(self._reap(remaining))
            if code is not None:
                return code
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)

    def _believed(self, code: int | None) -> int | None:
        """``code`` unless ``/proc`` shows this process still running (then None, and it is watched on)."""
        how, self._how = self._how or 'a wait by pid', ''
        if code is None or not self._still_running():
            return code
        self._anomaly(f'reported as exited with {code} by {how} while still running '
                      f'(state {_proc_stat(self.pid)}); watching it on')
        self.returncode = None
        if self._pidfd is None:
            self._open_pidfd()
        return None

    def _reap(self, timeout: float | None) -> int | None:
        assert self._pidfd is not None
        try:
            same = os.fstat(self._pidfd).st_ino == self._pidfd_inode
        except OSError:
            same = False
        if not same:  # the descriptor was closed behind our back and its number reused: it is not ours
            self._anomaly(f'pidfd {self._pidfd} no longer names this process; watching by pid')
            self._pidfd = None
            return super().poll()
        poller = select.poll()  # not select(): a pidfd's number can pass FD_SETSIZE in a long test session
        poller.register(self._pidfd, select.POLLIN)
        if not poller.poll(None if timeout is None else 1000.0 * timeout):
            return None  # still running
        try:
            info = os.waitid(os.P_PIDFD, self._pidfd, os.WEXITED | os.WNOHANG)
        except ChildProcessError:  # reaped by a pid-based wait elsewhere: Popen knows what it got
            info = None
        if info is None and self._still_running():  # readable with no exit to report, and running
            self._anomaly('its pidfd polled readable while it runs; watching by pid')
            os.close(self._pidfd)
            self._pidfd = None
            return None
        os.close(self._pidfd)
        self._pidfd = None
        if info is None:
            return super().poll()
        self._how = (f'waitid on its pidfd (pid {info.si_pid}, code {info.si_code}, status {info.si_status})')
        if info.si_pid != self.pid:
            self._anomaly(f'waitid on its pidfd reported pid {info.si_pid}')
        self.returncode = info.si_status if info.si_code == os.CLD_EXITED else -info.si_status
        return self.returncode


def note_anomaly(logs_dir: Path, name: str, text: str) -> None:
    """One line in ``logs/launcher.log``: what the watch of node ``name``'s process did not believe."""
    with open(logs_dir / 'launcher.log', 'a') as log:
        log.write(f'{time.time():.3f} {name}: {text}\n')


def stop(processes: dict[str, subprocess.Popen[bytes]], grace: float = 10.0) -> None:
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace
    for process in processes.values():
        remaining = max(0.1, deadline - time.monotonic())
        try:
            process.wait(timeout=remaining)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def stop_writing(processes: dict[str, subprocess.Popen[bytes]], parts: Path, *, quiet: float = 10.0,
                  grace: float = 10.0) -> None:
    """Stop every process (SIGINT) and wait for each to exit, as long as a part of the bag under ``parts``
    is open and still grows (a process writes what it made before it exits: the composed loop's
    publisher its backlog); once every part is closed, ``grace`` s more. A process is then killed (its
    part, if still open, is taken up to its last commit). Last, a part still open -- written by a
    process this one does not hold (the composed loop's publisher) -- is given until it stops growing."""
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    size, since = _bag_bytes_under(parts), time.monotonic()
    while any(process.poll() is None for process in processes.values()):
        time.sleep(0.05)
        grown, now = _bag_bytes_under(parts), time.monotonic()
        if grown != size:
            size, since = grown, now
        elif now - since > (quiet if _open_parts(parts) else grace):
            break
    stop(processes, grace=0.0)
    size, since = _bag_bytes_under(parts), time.monotonic()
    while _open_parts(parts) and time.monotonic() - since < 2.0:
        time.sleep(0.05)
        grown = _bag_bytes_under(parts)
        if grown != size:
            size, since = grown, time.monotonic()


def _open_parts(parts: Path) -> list[Path]:
    """The parts under ``parts`` with a database and no ``metadata.yaml`` yet (open, or their process killed)."""
    from rtht_common.bagfile import database_of

    if not parts.is_dir():
        return []
    return [part for part in parts.iterdir() if database_of(part).is_file() and not (part / 'metadata.yaml').exists()]


def _bag_bytes_under(directory: Path) -> int:
    """Bytes of every file under ``directory`` (0 when it does not exist)."""
    try:
        return sum(path.stat().st_size for path in directory.rglob('*') if path.is_file())
    except OSError:
        return 0


def exit_text(code: int) -> str:
    """``exited with code 3`` or ``was killed by SIGKILL``."""
    if code < 0:
        try:
            return f'was killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'was killed by signal {-code}'
    return f'exited with code {code}'


#: How long the recorder may write nothing to its bag, after the test ended, before it is taken for hung.
RECORDER_QUIET = 60.0


def wait_while_recording(recorder: subprocess.Popen[bytes], bag: Path, *, quiet: float,
                          progress: IO[str] | None = None, label: str = '', every: float = 5.0) -> bool:
    """Wait, once the test ended, until the recorder has closed ``bag`` (its ``metadata.yaml`` is
    written: the other processes may then be stopped while it exits) or has exited; False if it
    wrote nothing to ``bag`` for ``quiet`` s meanwhile (it hangs). It may have a backlog to write:
    at 10 kHz composed the loop publisher sends the last of 60 s of samples minutes after the end
    (``bench/realtime.py``), and the bag grows at each of the recorder's commits (``flush_interval``)
    until it closes. A wait longer than ``every`` s is told on ``progress`` every ``every`` s, with
    the bag's size."""
    size, since = _bag_bytes_under(bag), time.monotonic()
    started, told = since, since
    while True:
        try:
            recorder.wait(timeout=0.05)
            return True
        except subprocess.TimeoutExpired:
            pass
        if (bag / 'metadata.yaml').is_file():
            return True
        grown = _bag_bytes_under(bag)
        now = time.monotonic()
        if grown != size:
            size, since = grown, now
        elif now - since > quiet:
            return False
        if progress is not None and now - told >= every:
            told = now
            print(f'{label}: the test has ended; the recorder is still writing the bag ({grown / 1e6:.1f} MB, '
                  f'{now - started:.0f} s)', file=progress, flush=True)
