"""Test isolation: every pytest run gets a ROS domain of its own, localhost only, and no test's
processes outlive it.

A domain id is reserved with an exclusive lock on ``/tmp/rtht-ros-domain-N.lock``
held for the whole session, so two test runs on one machine never share a domain
and never hear each other; discovery is limited to this host, with the toolkit's Fast DDS
profile (``rtht_common.discovery``), as ``rtht run`` gives it to its nodes.

Within one run the tests share that domain, so a graph a failed test left running (its ``rtht run``
or its nodes, all of which name the test's ``tmp_path`` on their command line) would join the next
test's graph. After each test such processes are ended (SIGINT, then SIGKILL) and the test errors
naming them, so one failure stays one failure.
"""

from __future__ import annotations

import fcntl
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import pytest

_lock: IO[str] | None = None


def _reserve_domain() -> int:
    global _lock
    for domain in range(30, 101):
        handle = open(f'/tmp/rtht-ros-domain-{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _lock = handle
        return domain
    raise RuntimeError('no free ROS domain id in 30..100 for this test run')


os.environ['ROS_DOMAIN_ID'] = str(_reserve_domain())
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
try:  # the toolkit's discovery profile, as rtht run gives it: every node and ros2 call a test starts joins in ms
    from rtht_common.discovery import fast_discovery_environment
except ImportError:  # the workspace is not built: the tests that need it say so
    pass
else:
    os.environ.update(fast_discovery_environment(os.environ))


def _processes_naming(path: str) -> dict[int, str]:
    """Processes (not this one) with ``path`` in an argument of their command line: pid -> command."""
    found = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            parts = (entry / 'cmdline').read_bytes().decode(errors='replace').split('\0')
        except OSError:
            continue
        if any(path in part for part in parts):
            found[int(entry.name)] = ' '.join(parts).strip()
    return found


def _end(pids: list[int], grace: float = 10.0) -> None:
    for number in (signal.SIGINT, signal.SIGKILL):
        for pid in pids:
            try:
                os.kill(pid, number)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and any(Path(f'/proc/{pid}').exists() for pid in pids):
            time.sleep(0.1)


@pytest.fixture(autouse=True)
def _no_process_outlives_its_test(request: Any) -> Iterator[None]:
    tmp_path = request.getfixturevalue('tmp_path') if 'tmp_path' in request.fixturenames else None
    yield
    if tmp_path is None:
        return
    # A process that is exiting (the recorder closing a bag after SIGINT) is given a moment first.
    deadline = time.monotonic() + 5.0
    while (left := _processes_naming(str(tmp_path))) and time.monotonic() < deadline:
        time.sleep(0.2)
    if left:
        _end(list(left))
        pytest.fail('processes of this test outlived it (ended now, so they cannot join the next test):\n'
                    + '\n'.join(f'  {pid}: {command[:300]}' for pid, command in left.items()), pytrace=False)
