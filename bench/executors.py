"""Lockstep round trips per second through a ring of processes: EventsExecutor vs
SingleThreadedExecutor (the baseline), measured in the same run.

Usage (inside the workspace environment)::

    scripts/env.sh python bench/executors.py [--hops 4] [--steps 5000]

Each ring member forwards a DisplacementDemand to the next over the loop QoS; member
0 counts complete loops. The ratio printed is events / single.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time


def _qos(kind: str):  # noqa: ANN202
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from rtht_common.qos import loop_qos

    if kind == 'best_effort':
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    return loop_qos()


def member(index: int, hops: int, steps: int, qos: str = 'loop') -> None:
    import rclpy
    from rclpy.node import Node

    from rtht_common.process import make_executor
    from rtht_msgs.msg import DisplacementDemand

    rclpy.init()
    node = Node(f'ring_{index}')
    publisher = node.create_publisher(DisplacementDemand, f'ring_{(index + 1) % hops}', _qos(qos))
    started: list[float] = []
    done: list[float] = []

    def forward(msg: DisplacementDemand) -> None:
        if index == 0:
            if msg.step == 0:
                started.append(time.perf_counter())
            if msg.step >= steps:
                done.append(time.perf_counter())
                return
            msg.step += 1
        publisher.publish(msg)

    node.create_subscription(DisplacementDemand, f'ring_{index}', forward, _qos(qos))
    executor = make_executor()
    executor.add_node(node)
    if index == 0:
        while publisher.get_subscription_count() < 1 or node.count_publishers(f'ring_{index}') < 1:
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)  # bench only: let the rest of the ring match
        publisher.publish(DisplacementDemand(step=0))
    from rclpy.executors import ExternalShutdownException

    deadline = time.monotonic() + 120
    try:
        while not done and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        return
    if index == 0:
        print(f'{steps / (done[0] - started[0]):.1f}' if done else 'nan', flush=True)


def ring(kind: str, hops: int, steps: int, qos: str = 'loop') -> float:
    """Loops/s of a ring of ``hops`` processes on executor ``kind`` with QoS ``qos`` (loop or best_effort)."""
    env = dict(os.environ, RTHT_EXECUTOR=kind)
    common = ['--hops', str(hops), '--steps', str(steps), '--qos', qos]
    others = [subprocess.Popen([sys.executable, __file__, '--member', str(i), *common], env=env)
              for i in range(1, hops)]
    try:
        out = subprocess.run([sys.executable, __file__, '--member', '0', *common],
                             env=env, capture_output=True, text=True, timeout=180).stdout
    finally:
        for process in others:
            process.terminate()
            process.wait()
    return float(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--member', type=int)
    parser.add_argument('--hops', type=int, default=4)
    parser.add_argument('--steps', type=int, default=5000)
    parser.add_argument('--qos', choices=('loop', 'best_effort'), default='loop')
    args = parser.parse_args()
    if args.member is not None:
        member(args.member, args.hops, args.steps, args.qos)
        return
    single = ring('single', args.hops, args.steps)
    events = ring('events', args.hops, args.steps)
    print(f'{args.hops}-process ring, {args.steps} loops: SingleThreadedExecutor {single:.0f} loops/s (baseline), '
          f'EventsExecutor {events:.0f} loops/s, ratio {events / single:.2f}')


if __name__ == '__main__':
    main()
