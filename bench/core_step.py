"""Cost of one numerical-substructure step: plain floats (our core) vs a numpy 2x2
update (the baseline), measured in the same process.

Usage: scripts/env.sh python bench/core_step.py
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

from rtht_common.second_order import SecondOrderZOH, transition

STEPS = 200_000


def main() -> None:
    zoh = SecondOrderZOH(mass=1.0, damping=10.0, stiffness=1000.0, h=1e-3)
    phi = transition(mass=1.0, damping=10.0, stiffness=1000.0, h=1e-3)
    matrix = np.array([[phi.p11, phi.p12], [phi.p21, phi.p22]])
    state = np.array([0.001, 0.0])
    static = np.array([0.015, 0.0])

    def floats() -> None:
        x, v = 0.001, 0.0
        for _ in range(STEPS):
            x, v = zoh.step(x, v, 15.0)

    def numpy_step() -> None:
        z = state.copy()
        for _ in range(STEPS):
            z = static + matrix @ (z - static)

    t_numpy = min(timeit.repeat(numpy_step, number=1, repeat=3)) / STEPS
    t_floats = min(timeit.repeat(floats, number=1, repeat=3)) / STEPS
    print(f'numpy 2x2 step {t_numpy * 1e6:.2f} us (baseline), float core step {t_floats * 1e6:.2f} us, '
          f'speed-up {t_numpy / t_floats:.1f}x')


if __name__ == '__main__':
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
