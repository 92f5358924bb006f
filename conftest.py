"""Test isolation: every pytest run gets a ROS domain of its own, localhost only.

A domain id is reserved with an exclusive lock on ``/tmp/rtht-ros-domain-N.lock``
held for the whole session, so two test runs on one machine never share a domain
and never hear each other; discovery is limited to this host.
"""

from __future__ import annotations

import fcntl
import os
from typing import IO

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
