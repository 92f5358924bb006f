"""Cost of one step of a linear MDOF numerical substructure at 3, 10 and 30 DOF, against today's
single-DOF core (the baseline), measured in the same process.

Two cases per size: ``c_D`` held at zero (the step's matrices are cached: two small matrix-vector
products) and ``c_D`` changing every step, as it does while passivity control acts (one matrix
exponential of size 2n + 3 per step). The last column is the share of a 1 kHz period. Then the
whole reference loop (rig, transfer, passivity included) in steps per second at 3 DOF against the
single DOF, and the bare clock thread of ``bench/realtime.py`` at 1 kHz with each.

Usage: scripts/env.sh python bench/mdof_step.py
"""

from __future__ import annotations

import argparse
import time
import timeit

import numpy as np

from rtht_analysis.reference import run_reference
from rtht_bringup.config import shared_params
from rtht_numerical.excitation import Excitation
from rtht_numerical.mdof import LinearSubstructure
from rtht_numerical.structure import build_model
from rtht_numerical.substructure import NumericalSubstructure

STEPS = 5000


def chain(n: int) -> dict:
    """A shear frame of ``n`` 1 kg floors on 3 kN/m storeys, 2 % modal damping, the rig at floor 0."""
    k = np.diag(np.full(n, 6000.0)) - 3000.0 * (np.eye(n, k=1) + np.eye(n, k=-1))
    k[-1, -1] = 3000.0
    return {'mass': np.eye(n).tolist(), 'stiffness': k.tolist(), 'damping': {'modal': [0.02]}, 'interface_dof': 0}


def per_step(core: object, varying: bool) -> float:
    def run() -> None:
        for j in range(STEPS):
            core.advance(1000.0 * core.x, 0.5 + 1e-3 * j if varying else 0.0)  # type: ignore[attr-defined]

    return min(timeit.repeat(run, number=1, repeat=3)) / STEPS


def main() -> None:
    excitation = Excitation(kind='sine', amplitude=10.0, frequency=5.0)
    base = per_step(NumericalSubstructure(mass=1.0, damping=10.0, stiffness=1000.0, rate=1000.0,
                                          excitation=excitation), True)
    print(f'single DOF (today\'s core, baseline): {base * 1e6:.2f} us a step')
    for n in (3, 10, 30):
        model = build_model(chain(n))
        for varying in (False, True):
            core = LinearSubstructure(model=model, rate=1000.0, excitation=excitation)
            cost = per_step(core, varying)
            label = 'c_D changing every step' if varying else 'c_D = 0 (cached)'
            print(f'{n:2d} DOF, {label:24s}: {cost * 1e6:8.2f} us a step, {cost / base:6.1f}x the single DOF, '
                  f'{100 * cost * 1000.0:5.2f} % of a 1 kHz period')
    frame = {'numerical': {'model': 'linear', 'model_file': str(shared_params('models/three_storey.yaml')),
                           'excitation.type': 'ground_motion',
                           'excitation.record': str(shared_params('records/pulse_0.05g.txt')),
                           'excitation.trailing_zeros': 4.0, 'duration': 5.0},
             'rig_sim': {'specimen.model': 'linear', 'specimen.stiffness': 1000.0}, 'passivity': {'b': 25.0}}
    single = {'numerical': {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0,
                            'duration': 5.0}, 'passivity': {'b': 25.0}}
    rates = {}
    for name, config in (('single DOF', single), ('3-DOF frame', frame)):
        started = time.perf_counter()
        run = run_reference(config)
        rates[name] = run.steps / (time.perf_counter() - started)
    print(f"reference loop: single DOF {rates['single DOF']:.0f} steps/s (baseline), 3-DOF frame under a ground "
          f"motion {rates['3-DOF frame']:.0f} steps/s ({rates['3-DOF frame'] / rates['single DOF']:.2f}x)")
    # The real-time question at the benchmark's size: the bare clock thread of bench/realtime.py (absolute
    # deadlines, no ROS) at 1 kHz, passivity on, with today's loop and with the frame's.
    from realtime import bare_clock_thread

    seconds = 10.0
    ground = {key: value for key, value in frame['numerical'].items() if key != 'duration'}
    ground['excitation.trailing_zeros'] = seconds
    for name, numerical, rig in (('single DOF (baseline)', None, None),
                                 ('3-DOF frame', ground, frame['rig_sim'])):
        row = bare_clock_thread(1000.0, seconds, 0, numerical=numerical, rig=rig)
        print(f"bare clock thread 1 kHz, {name}: overruns {100 * row['overrun_fraction']:.3f} %, jitter p99 "
              f"{row['period_jitter_p99_ms']:.3f} ms, step p50 {row['step_p50_ms']:.3f} ms")


if __name__ == '__main__':
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
