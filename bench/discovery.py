"""How long a process joining a running graph waits before it is connected: Fast DDS's defaults
(the baseline) against the toolkit's profile (``rtht_common.discovery``), measured in the same run.

Usage (inside the workspace environment)::

    scripts/env.sh python bench/discovery.py [--trials 12]

Each trial starts a fresh *host* process (one node that publishes and subscribes on a topic) and,
1.5 s later (the host has announced itself and settled), a *joiner* process. The joiner creates
its node with a publisher and a subscription on the host's topics and times, from the node's
creation, until both are matched to the host's endpoints: the wait every ``rtht run`` node and
every ``ros2 --no-daemon`` call pays before it sees a running graph. The ratio printed is
profile / default of the means (the default's waits are bimodal).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

from rtht_common.discovery import PROFILE, PROFILES_VARIABLE


def host() -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node('discovery_host')
    node.create_publisher(String, 'to_joiner', 10)
    node.create_subscription(String, 'to_host', lambda _msg: None, 10)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


def joiner() -> None:
    import rclpy
    from std_msgs.msg import String

    rclpy.init()
    began = time.perf_counter()
    node = rclpy.create_node('discovery_joiner')
    publisher = node.create_publisher(String, 'to_host', 10)
    subscription = node.create_subscription(String, 'to_joiner', lambda _msg: None, 10)
    deadline = time.monotonic() + 30.0
    while (publisher.get_subscription_count() < 1 or subscription.get_publisher_count() < 1) \
            and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.001)
    waited = time.perf_counter() - began
    print(f'{waited:.4f}' if time.monotonic() < deadline else 'nan', flush=True)
    rclpy.try_shutdown()


def trial(profile: bool, domain: int) -> float:
    env = {key: value for key, value in os.environ.items() if key != PROFILES_VARIABLE}
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if profile:
        env[PROFILES_VARIABLE] = str(PROFILE)
    running = subprocess.Popen([sys.executable, __file__, '--role', 'host'], env=env)
    try:
        time.sleep(1.5)  # bench only: the host is up and has announced itself
        out = subprocess.run([sys.executable, __file__, '--role', 'joiner'], env=env, capture_output=True,
                             text=True, timeout=60).stdout
    finally:
        running.terminate()
        running.wait()
    return float(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--role', choices=('host', 'joiner'))
    parser.add_argument('--trials', type=int, default=12)
    parser.add_argument('--domain', type=int, default=117, help='a ROS domain no other test uses')
    args = parser.parse_args()
    if args.role == 'host':
        host()
        return
    if args.role == 'joiner':
        joiner()
        return
    waits: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(args.trials):
        for profile in (False, True):  # interleaved: both see the same machine
            waits[profile].append(trial(profile, args.domain))
    for profile, label in ((False, 'Fast DDS defaults (baseline)'), (True, 'toolkit profile')):
        values = waits[profile]
        slow = sum(value > 1.0 for value in values)
        print(f'{label}: join wait mean {statistics.fmean(values):.3f} s, median {statistics.median(values):.3f} s, '
              f'min {min(values):.3f} s, max {max(values):.3f} s, {slow} of {len(values)} over 1 s')
    # The default's waits are bimodal (some joins are answered at once, the rest wait for the next 3 s
    # announcement), so the mean is the figure to compare: it is what a run pays on average.
    print(f'ratio profile / default (means): {statistics.fmean(waits[True]) / statistics.fmean(waits[False]):.3f}')


if __name__ == '__main__':
    main()
