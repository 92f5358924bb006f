"""Separate processes in real time on the paper's test: the highest loop rate this host holds (``make bench``).

The demo's cubic sweep at b = 25 (``rig_calibrated.yaml`` + ``stability_sweep.yaml``: the paper's cubic
specimen through its resonance) with every loop node in a process of its own, in real time, the clock at
``timing.priority`` 50, at 1000, 500 and 250 Hz. A rate is held when the run ends as the same sweep at that
rate in lockstep does (b = 25 finishes at 1 kHz; at a lower rate the loop itself changes), with at most 0.5 %
of its periods overrun, at most 5 % of the clock's inputs late and a loop latency p99 of at most 2 periods
(issue "Record where the samples are born"). Each run is printed beside the bare clock thread at the same rate
and priority (``bench/realtime.py``), measured just before it, with the CPU the graph used and the DDS
deliveries a step makes between the processes.

Usage (inside the workspace environment)::

    scripts/env.sh python bench/separate_rates.py [--rates 1000 500 250] [--priority 50]

Each run takes the sweep's 50 s of wall time; nothing here is a test.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from realtime import GraphCpu, bare_clock_thread  # noqa: E402

#: DDS deliveries a step between the separate processes, with each process writing its own bag part:
#: demand -> transfer, state -> passivity, command -> rig_sim, feedback -> transfer, passivity and numerical,
#: damping -> numerical (energy has no loop reader: published only while one is matched). With the recorder
#: reading every loop topic (before the bag in parts), six more: 13.
DELIVERIES = 7


def sweep(rate: float, priority: int, *, timing: str = 'realtime') -> dict:
    """One run of the sweep at b = 25 and ``rate``: real time with every node in a process of its own (its
    summary, with the graph's CPU), or the lockstep baseline (composed: the same numbers, fast)."""
    from rtht_bringup.config import load_config, shared_params
    from rtht_bringup.launcher import run_test

    sets = ['passivity.b=25.0', f'*.timing.mode={timing}', f'*.rate={rate!r}']
    if timing == 'realtime':
        sets += [f'numerical.timing.priority={priority}', '*.timing.max_overrun_fraction=1.0']
    config = load_config([shared_params('rig_calibrated.yaml'), shared_params('stability_sweep.yaml')], sets)
    with tempfile.TemporaryDirectory() as directory:
        cpu = GraphCpu(directory, start=5.0, length=20.0)
        summary = run_test(config, Path(directory) / 'run', progress=None, composed=timing == 'lockstep').summary
        summary['cpu'] = cpu.result()
    return summary


def held(summary: dict, rate: float, lockstep: dict) -> tuple[bool, str]:
    """Whether the run held ``rate``: it ends as the lockstep run at that rate does (the same outcome, within
    1 % of its steps -- at a lower rate the loop itself changes, and may lose stability in lockstep too) with
    the timing criteria."""
    timing = summary.get('timing') or {}
    periods = max(1, timing.get('periods', 0) or summary['steps'])
    over = timing.get('overrun_fraction', 1.0)
    # the clock's own late inputs (feedback or damping not there when its period needed them), a period each
    late = (timing.get('nodes', {}).get('numerical', {}).get('late_samples', periods)) / (2 * periods)
    latency = timing.get('loop_latency_p99_ms', float('inf')) * rate / 1e3
    same = summary['outcome'] == lockstep['outcome'] and abs(summary['steps'] - lockstep['steps']) <= 0.01 * max(
        1, lockstep['steps'])
    ok = same and over <= 0.005 and late <= 0.05 and latency <= 2.0
    return ok, (f'{summary["outcome"]} after {summary["steps"]} steps (lockstep at this rate, the baseline: '
                f'{lockstep["outcome"]} after {lockstep["steps"]}), overruns {100 * over:.3f} %, late '
                f'{100 * late:.1f} % of the clock\'s inputs, loop latency p99 {latency:.2f} periods')


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--rates', type=float, nargs='+', default=[1000.0, 500.0, 250.0])
    parser.add_argument('--priority', type=int, default=50)
    args = parser.parse_args()
    best = 0.0
    for rate in args.rates:
        base = bare_clock_thread(rate, 10.0, args.priority)
        lockstep = sweep(rate, args.priority, timing='lockstep')
        summary = sweep(rate, args.priority)
        ok, text = held(summary, rate, lockstep)
        print(f'separate processes, {rate:g} Hz, priority {args.priority}: {text} -- '
              f'{"held" if ok else "not held"} (bare clock thread: {100 * base["overrun_fraction"]:.3f} % '
              f'overruns); CPU of the graph: {summary["cpu"]}; {DELIVERIES} DDS deliveries a step', flush=True)
        if ok:
            best = max(best, rate)
    print(f'highest rate held by separate processes on the cubic sweep at b = 25: '
          f'{f"{best:g} Hz" if best else "none of " + ", ".join(f"{r:g}" for r in args.rates)}')


if __name__ == '__main__':
    main()
