"""How fast the RTHS benchmark runs: steps per second of case 1 (4096 Hz) through the in-process
reference loop (the baseline), the composed graph (the four loop nodes in one process) and the graph
in separate processes, all lockstep, measured in the same process one after the other; then the
time a whole record (168,673 steps) takes at each rate. For the graph, the loop's own rate (steps
over the test's wall time, from its timing report) and the rate with start-up and shut-down.

Usage: scripts/env.sh python bench/benchmark_graph.py [SECONDS]   (default 2 s of test time)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from rtht_analysis.reference import run_reference
from rtht_bringup.benchmark import DURATION, RATE, benchmark_config, write_model
from rtht_bringup.launcher import run_test
from rtht_rig_sim.plant import BenchmarkPlantParameters


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('seconds', type=float, nargs='?', default=2.0, help='test time of each run (s)')
    seconds = parser.parse_args().seconds
    steps = round(seconds * RATE)
    plant = BenchmarkPlantParameters()
    with tempfile.TemporaryDirectory() as directory:
        out = Path(directory)
        config = benchmark_config(1, write_model(out / 'model.yaml', 1, plant), plant, duration=seconds)
        rates: dict[str, tuple[float, float]] = {}
        start = time.perf_counter()
        run_reference(config)
        elapsed = time.perf_counter() - start
        rates['in-process reference loop'] = (steps / elapsed, steps / elapsed)
        for label, composed in (('graph, composed', True), ('graph, separate processes', False)):
            start = time.perf_counter()
            result = run_test(config, out / label.replace(' ', '_').replace(',', ''), progress=None,
                              composed=composed)
            elapsed = time.perf_counter() - start  # start-up and bag included, as a user waits for them
            assert result.summary['outcome'] == 'finished', result.summary
            rates[label] = (float(result.summary['timing']['steps_per_second']), steps / elapsed)
    baseline = rates['in-process reference loop'][0]
    whole = round(DURATION * RATE)
    print(f'RTHS benchmark case 1, {steps} steps at {RATE:g} Hz (lockstep)')
    for label, (loop, total) in rates.items():
        print(f'  {label:<28} loop {loop:6.0f} steps/s ({loop / baseline:4.2f}x the in-process loop), with '
              f'start-up {total:6.0f} steps/s; whole record {whole / loop / 60:5.1f} min')


if __name__ == '__main__':
    main()
