"""Test hosts on one machine: a network namespace per site, joined by veth pairs on a bridge.

``rtht run --sites`` puts site A and site B of a distributed test on "hosts" of their own:
each site's nodes run in a Linux network namespace (``ip netns``) whose only interfaces are
its loopback and one end of a veth pair; the other ends hang on a bridge in the calling
namespace, which has an address on the same subnet so that ``rtht run`` itself (in the
calling namespace) follows the test. DDS traffic between the sites crosses the veths as it
would cross a LAN.

Discovery: every participant keeps ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (nothing
leaves the machine, no multicast needed) and names the other hosts in ``ROS_STATIC_PEERS``:
Fast DDS then sends its discovery to those addresses by unicast. (With the default range,
SUBNET, multicast discovery over the bridge works as well; static peers are chosen because
they are what a lab's routed or firewalled network needs, and they keep a test's traffic to
the hosts it names.) Needs root (``ip netns add``); :func:`unavailable` says why not.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass, field
from types import TracebackType

SITES = ('a', 'b')


class NetworkError(RuntimeError):
    """The test network could not be made; the message says which command failed and why."""


def unavailable() -> str | None:
    """Why network namespaces cannot be made here, or None when they can."""
    if shutil.which('ip') is None:
        return 'the ip command (iproute2) is not installed'
    if os.geteuid() != 0:
        return 'network namespaces need root (ip netns add): run as root, or run each site with rtht run --site'
    return None


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(['ip', *args], capture_output=True, text=True)
    if check and result.returncode != 0:
        raise NetworkError(f'ip {" ".join(args)} failed: {result.stderr.strip() or result.returncode}')
    return result


def _remove_stale() -> None:
    """Remove the namespaces and bridges of earlier runs whose process is gone (killed runs)."""
    listing = _ip('netns', 'list', check=False).stdout.split()
    links = _ip('-o', 'link', 'show', check=False).stdout
    for name in set(listing) | set(re.findall(r'\d+: (rtbr\d+)[:@]', links)):
        match = re.fullmatch(r'rt(?:ht|br)(\d+)[ab]?', name)
        if match is None:
            continue
        try:
            os.kill(int(match.group(1)), 0)
        except ProcessLookupError:
            if name.startswith('rtbr'):
                _ip('link', 'del', name, check=False)
            else:
                _ip('netns', 'del', name, check=False)
        except PermissionError:
            pass


@dataclass
class TestNetwork:
    """Two namespaced hosts (sites ``a`` and ``b``) and the calling namespace on one bridge.

    Use as a context manager: entering makes the namespaces, leaving removes them.
    """

    __test__ = False

    tag: int = field(default_factory=os.getpid)
    addresses: dict[str, str] = field(default_factory=dict)
    namespaces: dict[str, str] = field(default_factory=dict)
    bridge: str = ''
    host_address: str = ''

    def __enter__(self) -> TestNetwork:
        reason = unavailable()
        if reason is not None:
            raise NetworkError(reason)
        _remove_stale()
        used = _ip('-o', '-4', 'addr', 'show', check=False).stdout
        subnet = next((f'10.213.{third}' for third in range(self.tag % 200 + 1, 255)
                       if f'10.213.{third}.' not in used), None)
        if subnet is None:
            raise NetworkError('no free 10.213.x.0/24 subnet for the test network')
        self.bridge = f'rtbr{self.tag}'
        self.host_address = f'{subnet}.1'
        try:
            _ip('link', 'add', self.bridge, 'type', 'bridge')
            _ip('addr', 'add', f'{self.host_address}/24', 'dev', self.bridge)
            _ip('link', 'set', self.bridge, 'up')
            for index, site in enumerate(SITES):
                namespace = f'rtht{self.tag}{site}'
                veth = f'rtv{self.tag}{site}'
                _ip('netns', 'add', namespace)
                self.namespaces[site] = namespace
                _ip('link', 'add', veth, 'type', 'veth', 'peer', 'name', 'eth0', 'netns', namespace)
                _ip('link', 'set', veth, 'master', self.bridge, 'up')
                self.addresses[site] = f'{subnet}.{index + 2}'
                _ip('-n', namespace, 'addr', 'add', f'{self.addresses[site]}/24', 'dev', 'eth0')
                _ip('-n', namespace, 'link', 'set', 'lo', 'up')
                _ip('-n', namespace, 'link', 'set', 'eth0', 'up')
        except NetworkError:
            self.remove()
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.remove()

    def remove(self) -> None:
        """Delete the namespaces and the bridge (their veths go with them); idempotent."""
        for namespace in self.namespaces.values():
            _ip('netns', 'del', namespace, check=False)
        self.namespaces = {}
        if self.bridge:
            _ip('link', 'del', self.bridge, check=False)
            self.bridge = ''

    def peers(self) -> str:
        """``ROS_STATIC_PEERS`` naming every host of the test network."""
        return ';'.join([self.host_address, *self.addresses.values()])

    def environment(self) -> dict[str, str]:
        """Discovery settings for every participant of the test (the sites' and rtht run's)."""
        return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': self.peers()}

    def prefix(self, site: str) -> list[str]:
        """Command prefix that runs a process on ``site``'s host."""
        return ['ip', 'netns', 'exec', self.namespaces[site]]
