"""What a lossy network does to the loop topics' QoS: reliable against best effort (needs root, nft).

Two test hosts (network namespaces on a bridge, :mod:`rtht_bringup.netns`); a writer at site
A publishes a ``physical_feedback``-sized sample at 1 kHz for a few seconds, a reader at site
B receives it; nftables on B's interface drops a fraction of the incoming UDP datagrams (the
kernel here has no netem). Both hosts share this machine's monotonic clock, so one-way
latencies are exact. Printed per QoS and loss: samples received, one-way latency p50/p99/max,
the longest gap between consecutive samples, and the longest stall of the reliable stream
(samples that arrive late because one before them was lost and resent: head-of-line blocking).

Usage (inside the workspace environment, as root)::

    scripts/env.sh python bench/lossy_link.py [--seconds 5] [--loss 0 1 5]

Figures are machine- and load-dependent; nothing here is a test.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

RATE = 1000.0


def _qos(kind: str) -> object:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                      reliability=ReliabilityPolicy.RELIABLE if kind == 'reliable' else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def writer(kind: str, seconds: float) -> None:
    import rclpy

    from rtht_msgs.msg import PhysicalFeedback

    rclpy.init()
    node = rclpy.create_node('lossy_writer')
    publisher = node.create_publisher(PhysicalFeedback, 'probe', _qos(kind))
    deadline = time.monotonic() + 30.0
    while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)
    start = time.monotonic()
    for step in range(int(seconds * RATE)):
        due = start + step / RATE
        while time.monotonic() < due:
            pass
        publisher.publish(PhysicalFeedback(step=step, x=time.monotonic()))
    time.sleep(4.0)  # let retransmissions finish
    node.destroy_node()
    rclpy.shutdown()


def reader(kind: str, seconds: float) -> None:
    import rclpy

    from rtht_msgs.msg import PhysicalFeedback

    rclpy.init()
    node = rclpy.create_node('lossy_reader')
    arrivals: list[tuple[int, float, float]] = []
    node.create_subscription(PhysicalFeedback, 'probe',
                             lambda msg: arrivals.append((msg.step, msg.x, time.monotonic())), _qos(kind))
    deadline = time.monotonic() + 30.0 + seconds + 6.0
    quiet_since = time.monotonic()
    while time.monotonic() < deadline:
        count = len(arrivals)
        rclpy.spin_once(node, timeout_sec=0.05)
        if len(arrivals) != count:
            quiet_since = time.monotonic()
        elif arrivals and time.monotonic() - quiet_since > 4.5:
            break
    latencies = sorted(received - sent for _, sent, received in arrivals)
    times = [received for _, _, received in arrivals]
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]

    def quantile(q: float) -> float:
        return latencies[min(len(latencies) - 1, int(q * len(latencies)))] if latencies else float('nan')

    print(json.dumps({'received': len(arrivals), 'sent': int(seconds * RATE), 'p50_ms': 1e3 * quantile(0.5),
                      'p99_ms': 1e3 * quantile(0.99), 'max_ms': 1e3 * (latencies[-1] if latencies else float('nan')),
                      'max_gap_ms': 1e3 * max(gaps, default=float('nan'))}))
    node.destroy_node()
    rclpy.shutdown()


def _drop(namespace: str, percent: float) -> None:
    """nftables in ``namespace``: drop ``percent`` % of incoming UDP datagrams (0 removes the rule)."""
    subprocess.run(['ip', 'netns', 'exec', namespace, 'nft', 'delete', 'table', 'inet', 'rtht_loss'],
                   capture_output=True)
    if percent <= 0:
        return
    script = ('table inet rtht_loss {\n chain input {\n  type filter hook input priority 0;\n'
              f'  meta l4proto udp numgen random mod 1000 < {int(round(10 * percent))} drop\n }}\n}}\n')
    subprocess.run(['ip', 'netns', 'exec', namespace, 'nft', '-f', '-'], input=script, text=True, check=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--loss', type=float, nargs='+', default=[0.0, 1.0, 5.0], help='loss (%%) on the link')
    parser.add_argument('--role', choices=('writer', 'reader'), help=argparse.SUPPRESS)
    parser.add_argument('--qos', default='reliable', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == 'writer':
        writer(args.qos, args.seconds)
        return 0
    if args.role == 'reader':
        reader(args.qos, args.seconds)
        return 0
    from rtht_bringup.netns import TestNetwork, unavailable

    reason = unavailable() or (None if subprocess.run(['which', 'nft'], capture_output=True).returncode == 0
                               else 'nft (nftables) is not installed')
    if reason is not None:
        print(f'lossy_link: skipped: {reason}')
        return 0
    me = str(Path(__file__).resolve())
    print(f'{"QoS":>11} | {"loss %":>6} | {"received":>9} | {"p50 ms":>7} | {"p99 ms":>7} | {"max ms":>8} | '
          f'{"max gap ms":>10}')
    with TestNetwork() as network:
        env = {**os.environ, **network.environment(), 'ROS_DOMAIN_ID': str(os.getpid() % 100 + 101)}
        for loss in args.loss:
            _drop(network.namespaces['b'], loss)
            for kind in ('reliable', 'best_effort'):
                common = [sys.executable, me, '--seconds', str(args.seconds), '--qos', kind]
                read = subprocess.Popen([*network.prefix('b'), *common, '--role', 'reader'], env=env,
                                        stdout=subprocess.PIPE, text=True)
                write = subprocess.Popen([*network.prefix('a'), *common, '--role', 'writer'], env=env)
                out, _ = read.communicate(timeout=120)
                write.wait(timeout=60)
                figures = json.loads(out.strip().splitlines()[-1])
                print(f'{kind:>11} | {loss:>6g} | {figures["received"]:>5}/{figures["sent"]:<4}| '
                      f'{figures["p50_ms"]:>7.3f} | {figures["p99_ms"]:>7.2f} | {figures["max_ms"]:>8.1f} | '
                      f'{figures["max_gap_ms"]:>10.1f}', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
