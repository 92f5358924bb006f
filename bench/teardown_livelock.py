"""How often a participant's teardown livelocks in Fast DDS (docs/troubleshooting.md).

Each round starts ``--processes`` Python processes on one domain at the same instant; each does what
``ros2 node list --no-daemon`` does (``rclpy.init``, a node, 0.5 s of spinning, ``destroy_node``,
``try_shutdown``), so every teardown meets the others' discovery traffic. A process still alive
``--hung-after`` seconds after its round began is hung: it gets SIGABRT, faulthandler prints its Python
stack, and the frame it hung in is counted. Prints the participants destroyed and the hangs by frame.

Measured here (6 processes a round): 1 hang in 900 participants, then 2 in about 1,100, each in
rclpy's ``Node.destroy_node``.

Usage: scripts/env.sh python bench/teardown_livelock.py [--rounds N] [--processes K] [--domain D]
(about 3 s a round on 2 cores, plus ``--hung-after`` for each hang).
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import time

from rtht_common.stacks import abort_for_stacks, innermost_frame

CHILD = '''
import rclpy
rclpy.init()
node = rclpy.create_node('teardown_probe')
end = __import__('time').monotonic() + 0.5
while __import__('time').monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
node.destroy_node()
rclpy.try_shutdown()
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=150)
    parser.add_argument('--processes', type=int, default=6)
    parser.add_argument('--domain', type=int, default=28, help='a ROS domain no test is using')
    parser.add_argument('--hung-after', type=float, default=30.0, help='s after a round began')
    args = parser.parse_args()
    env = {**os.environ, 'ROS_DOMAIN_ID': str(args.domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'PYTHONFAULTHANDLER': '1'}
    try:
        from rtht_common.discovery import fast_discovery_environment
    except ImportError:
        pass
    else:
        env.update(fast_discovery_environment(env))  # the profile rtht run and the tests use
    hangs: collections.Counter[str] = collections.Counter()
    for round_index in range(args.rounds):
        began = time.monotonic()
        children = [subprocess.Popen([sys.executable, '-c', CHILD], env=env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True) for _ in range(args.processes)]
        for child in children:
            try:
                child.communicate(timeout=max(0.1, args.hung_after - (time.monotonic() - began)))
            except subprocess.TimeoutExpired:
                frame = innermost_frame(abort_for_stacks(child)[1]) or 'no stack printed'
                hangs[frame] += 1
                print(f'round {round_index}: hung in {frame}', flush=True)
    print(f'{args.rounds * args.processes} participants destroyed, {sum(hangs.values())} hung')
    for frame, count in hangs.most_common():
        print(f'  {count} in {frame}')


if __name__ == '__main__':
    main()
