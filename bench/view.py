"""The live view's cost to a real-time test (``make bench``): real time, composed, 1 kHz.

Three runs of the same test, interleaved (a, b, c, a, b, c): **a** no view; **b** the view
(``rtht run --view``) with no client; **c** the view with a Foxglove protocol client subscribed to
every channel and reading it all (what the Foxglove app does with the repository's layout). Each
figure is printed beside run **b**'s, measured in the same process, as a ratio and a difference in
points; the issue's target is overruns within max(1.5x, +0.05 points) of the run without a client.

Usage (inside the workspace environment)::

    scripts/env.sh python bench/view.py [--duration S] [--rate HZ] [--repeat N]

Timings are machine- and load-dependent; nothing here is a test.
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from realtime import bare_clock_thread  # noqa: E402

SINE = {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return int(probe.getsockname()[1])


def run(*, view: bool, client: bool, duration: float, rate: float, priority: int) -> dict[str, Any]:
    """One real-time composed run; its timing block, and what the client received."""
    from rtht_bringup.launcher import run_test

    nodes = ('numerical', 'transfer', 'rig_sim', 'passivity')
    config: dict[str, dict[str, Any]] = {node: {'rate': rate, 'timing.mode': 'realtime',
                                                'timing.max_overrun_fraction': 1.0, 'timing.max_input_age': 5.0}
                                         for node in nodes}
    config['numerical'].update(SINE, duration=duration)
    config['numerical']['timing.priority'] = priority
    config['passivity']['b'] = 25.0
    port = _free_port()
    config['view'] = {'port': port}
    received: dict[str, int] = {}
    watcher: threading.Thread | None = None
    stop = threading.Event()
    if client:
        def watch() -> None:
            from foxglove_client import ProtocolClient

            connection = ProtocolClient(f'ws://127.0.0.1:{port}', open_timeout=60.0).start_reading()
            connection.wait(lambda: len(connection.channels) >= 10, 'every channel', timeout=60.0)
            connection.subscribe(sorted(connection.channels))
            stop.wait()
            received.update({topic: len(samples) for topic, samples in connection.samples.items()})
            connection.close()

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
    try:
        with tempfile.TemporaryDirectory() as directory:
            result = run_test(config, Path(directory) / 'run', progress=None, composed=True, view=view)
    finally:
        stop.set()
        if watcher is not None:
            watcher.join(timeout=30.0)
    timing = dict(result.summary['timing'])
    timing['received'] = sum(received.values())
    return timing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=60.0, help='seconds per run (default 60)')
    parser.add_argument('--rate', type=float, default=1000.0, help='loop rate (Hz)')
    parser.add_argument('--repeat', type=int, default=2, help='rounds of the three runs')
    parser.add_argument('--priority', type=int, default=50,
                        help="the clock thread's timing.priority (default 50, as bench/realtime.py's targets)")
    args = parser.parse_args()
    kinds = {'no view': (False, False), 'view, no client': (True, False), 'view, a client on every channel':
             (True, True)}
    results: dict[str, list[dict[str, Any]]] = {kind: [] for kind in kinds}
    machine = []
    for _ in range(args.repeat):
        # What Python itself holds on the machine right now (bench/realtime.py's baseline), per round.
        machine.append(bare_clock_thread(args.rate, 5.0, args.priority)['overrun_fraction'])
        for kind, (view, client) in kinds.items():
            results[kind].append(run(view=view, client=client, duration=args.duration, rate=args.rate,
                                     priority=args.priority))
    base = sum(t['overrun_fraction'] for t in results['view, no client']) / args.repeat
    print(f'live view cost, realtime composed {args.rate:g} Hz, priority {args.priority}, {args.duration:g} s runs '
          f'x {args.repeat} '
          f'(bare clock thread before each round: {", ".join(f"{100 * m:.3f}" for m in machine)} % overruns):')
    for kind, timings in results.items():
        over = sum(t['overrun_fraction'] for t in timings) / len(timings)
        jitter = max(t['period_jitter_p99_ms'] for t in timings)
        ratio = over / base if base > 0 else float('inf') if over > 0 else 1.0
        each = ', '.join(f'{100 * t["overrun_fraction"]:.3f}' for t in timings)
        line = (f'  {kind}: overruns {100 * over:.3f} % ({ratio:.2f}x, {100 * (over - base):+.3f} points on the '
                f'view without a client; runs {each} %), jitter p99 max {jitter:.3f} ms')
        if kind.endswith('every channel'):
            received = sum(t['received'] for t in timings) / len(timings)
            within = over <= max(1.5 * base, base + 0.0005)
            line += (f', {received:.0f} messages received per run; target max(1.5x, +0.05 points): '
                     f'{"met" if within else "missed"}')
        print(line)


if __name__ == '__main__':
    main()
