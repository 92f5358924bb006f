"""The demo's sweep in real time, composed, at 1 kHz, against the same sweep in lockstep (``make bench``).

The target of issue 17: ``stability_sweep.yaml`` on the calibrated rig (``rtht demo``'s test), run
in real time with the four loop nodes composed, ends as lockstep does -- b = 0 aborted at the same
step within 1 %, b = 1 and b = 25 finished with peaks within 1 %. The baseline is the lockstep run
of the same configuration, measured in the same run of this script; each real-time run's timing
(overruns, late samples) is printed beside it, since a real-time run equals lockstep only while
nothing it used was late.

Usage (inside the workspace environment)::

    scripts/env.sh python bench/sweep_realtime.py [--gains 0 1 25] [--priority 50]

Each real-time run takes the sweep's 50 s of wall time; nothing here is a test.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path


def sweep_run(gain: float, *, timing: str, priority: int) -> dict:
    """One composed run of the demo's sweep at ``gain``: its ``summary.json``."""
    from rtht_bringup.config import load_config, shared_params
    from rtht_bringup.launcher import run_test

    sets = [f'passivity.b={gain!r}', f'*.timing.mode={timing}']
    if timing == 'realtime':
        sets.append(f'numerical.timing.priority={priority}')
    config = load_config([shared_params('rig_calibrated.yaml'), shared_params('stability_sweep.yaml')], sets)
    with tempfile.TemporaryDirectory() as directory:
        return run_test(config, Path(directory) / 'run', progress=None, composed=True).summary


def compare(gain: float, lockstep: dict, realtime: dict) -> str:
    """The real-time run against its lockstep baseline: the outcome, the step it ended at and the
    peak |x_P|, with the relative differences the target bounds (1 %)."""
    steps = (realtime['steps'] - lockstep['steps']) / max(1, lockstep['steps'])
    peak = (realtime['peak_abs_x_physical'] - lockstep['peak_abs_x_physical']) / max(
        lockstep['peak_abs_x_physical'], 1e-12)
    timing = realtime.get('timing') or {}
    same = realtime['outcome'] == lockstep['outcome'] and abs(steps) <= 0.01 and abs(peak) <= 0.01
    return (f'b = {gain:g}: lockstep (baseline) {lockstep["outcome"]} after {lockstep["steps"]} steps, peak |x_P| '
            f'{1e3 * lockstep["peak_abs_x_physical"]:.3f} mm; realtime composed {realtime["outcome"]} after '
            f'{realtime["steps"]} steps ({100 * steps:+.2f} %), peak {1e3 * realtime["peak_abs_x_physical"]:.3f} mm '
            f'({100 * peak:+.2f} %); overruns {100 * timing.get("overrun_fraction", 0.0):.3f} %, late samples '
            f'{timing.get("late_samples", 0)}: {"within 1 %" if same else "NOT within 1 %"}')


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--gains', type=float, nargs='+', default=[0.0, 1.0, 25.0])
    parser.add_argument('--priority', type=int, default=50, help='numerical.timing.priority of the real-time runs')
    args = parser.parse_args()
    rows = []
    for gain in args.gains:
        lockstep = sweep_run(gain, timing='lockstep', priority=0)
        realtime = sweep_run(gain, timing='realtime', priority=args.priority)
        rows.append(compare(gain, lockstep, realtime))
        print(rows[-1], flush=True)


if __name__ == '__main__':
    main()
