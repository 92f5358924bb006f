"""Test isolation: each test runs on a ROS domain other than its neighbours', localhost only, and no
test's processes outlive it.

A pytest run reserves a few domain ids, each with an exclusive lock on
``/tmp/rtht-ros-domain-N.lock`` held for the whole session, so two test runs on one machine never
share a domain and never hear each other; discovery is limited to this host, with the toolkit's Fast
DDS profile (``rtht_common.discovery``), as ``rtht run`` gives it to its nodes.

Each test runs on the next of those domains in turn (``ROS_DOMAIN_ID`` is set before any of its
fixtures start a node), so what a failed test left behind cannot join the next tests' graphs: its
processes (its ``rtht run`` or its nodes, all of which name the test's ``tmp_path`` on their command
line), which are also ended after it (SIGINT, then SIGKILL; the test then errors naming them), and
the nodes it created in this process, which live on as long as anything holds them (a traceback
does) and which ``rtht_common.testing.isolated_context`` destroys when it can. One failure stays one
failure. The ros2 daemons the tests' ``ros2`` calls started are stopped when the session ends.
"""

from __future__ import annotations

import fcntl
import itertools
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import pytest

_locks: list[IO[str]] = []
#: How many domains a test run takes in turn: a leftover of one test meets a test this many tests later.
DOMAINS_PER_RUN = 8


def _reserve_domains(wanted: int = DOMAINS_PER_RUN) -> list[int]:
    domains = []
    for domain in range(30, 102):  # 0..101 keep Fast DDS's ports below Linux's ephemeral range
        handle = open(f'/tmp/rtht-ros-domain-{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _locks.append(handle)
        domains.append(domain)
        if len(domains) == wanted:
            break
    if not domains:
        raise RuntimeError('no free ROS domain id in 30..101 for this test run')
    return domains


_DOMAINS = _reserve_domains()
_turn = itertools.count()
os.environ['ROS_DOMAIN_ID'] = str(_DOMAINS[0])
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
try:  # the toolkit's discovery profile, as rtht run gives it: every node and ros2 call a test starts joins in ms
    from rtht_common.discovery import fast_discovery_environment
except ImportError:  # the workspace is not built: the tests that need it say so
    pass
else:
    os.environ.update(fast_discovery_environment(os.environ))


@pytest.fixture(autouse=True)
def _a_domain_of_its_own() -> Iterator[int]:
    """The next of this run's domains, for everything the test starts (autouse: before its other fixtures)."""
    domain = _DOMAINS[next(_turn) % len(_DOMAINS)]
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    yield domain


def pytest_sessionfinish(session: Any, exitstatus: int) -> None:
    """Stop the ros2 daemons of this run's domains (``ros2`` starts one per domain by itself)."""
    ours = {str(domain) for domain in _DOMAINS}

    def ours_daemon(argv: list[str]) -> bool:
        if 'ros2-daemon' not in argv or '--ros-domain-id' not in argv:
            return False
        index = argv.index('--ros-domain-id') + 1
        return index < len(argv) and argv[index] in ours

    _end(list(_processes(ours_daemon)), grace=5.0)


def _processes(wanted: Any) -> dict[int, str]:
    """Processes (not this one) whose argument list ``wanted(argv)`` accepts: pid -> command line."""
    found = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            argv = (entry / 'cmdline').read_bytes().decode(errors='replace').split('\0')
        except OSError:  # it ended while listed
            continue
        if wanted(argv):
            found[int(entry.name)] = ' '.join(argv).strip()
    return found


def _processes_naming(path: str) -> dict[int, str]:
    """Processes (not this one) with ``path`` in an argument of their command line: pid -> command."""
    return _processes(lambda argv: any(path in part for part in argv))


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
