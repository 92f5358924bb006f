"""Cost of one loop sample of the simulated rig (servo, 10 internal steps) with each friction law,
against the frictionless servo measured in the same process.

Usage: scripts/env.sh python bench/friction.py
"""

from __future__ import annotations

import argparse
import math
import timeit

from rtht_common.params import resolve
from rtht_rig_sim.config import PARAMETERS, build_core

SAMPLES = 5000
LAWS = {
    'none (baseline)': {},
    'coulomb': {'friction.coulomb': 5.0},
    'stribeck': {'friction.model': 'stribeck', 'friction.coulomb': 5.0, 'friction.static': 8.0,
                 'friction.viscous': 20.0},
    'lugre': {'friction.model': 'lugre', 'friction.coulomb': 5.0, 'friction.static': 8.0,
              'friction.viscous': 20.0},
}


def per_sample(settings: dict[str, object]) -> float:
    commands = [0.002 * math.sin(2 * math.pi * 5.0 * j / 1000.0) for j in range(SAMPLES)]

    def run() -> None:
        rig = build_core(resolve(PARAMETERS, {'actuator.model': 'servo', **settings}))
        for j, command in enumerate(commands):
            rig.step(j, command)

    return min(timeit.repeat(run, number=1, repeat=3)) / SAMPLES


def main() -> None:
    baseline = per_sample(LAWS['none (baseline)'])
    for name, settings in LAWS.items():
        cost = baseline if not settings else per_sample(settings)
        print(f'rig sample, servo, friction {name:16}: {cost * 1e6:6.1f} us ({cost / baseline:.2f}x; '
              f'{100 * cost * 1000:.1f} % of a 1 kHz period)')


if __name__ == '__main__':
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
