"""The emulated system: the hybrid test with a perfect transfer system, computed offline.

Paper section 3.2: with ``T(s) = 1`` the numerical mass carries the specimen
directly, ``m x'' + c x' + k x + f_P(x) = f(t)``. It is integrated from rest with
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10; for an impulse, steps of at
most a quarter sample so that the end of the pulse is resolved) and sampled at the loop instants,
from the run's own parameters, so any bag can be compared with its ideal. In
displacement mode the ideal is the demand itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from rtht_numerical.config import build_excitation
from rtht_rig_sim.specimen import Specimen


def emulated_displacement(values: Mapping[str, Mapping[str, Any]], steps: int) -> np.ndarray:
    """``x`` of the emulated system at ``t_j = j / rate``, ``j < steps`` (m)."""
    numerical, rig = values['numerical'], values['rig_sim']
    rate = float(numerical['rate'])
    excitation = build_excitation(numerical)
    times = np.arange(steps) / rate
    if numerical['mode'] == 'displacement':
        return np.array([excitation.value(t) for t in times])
    mass, damping, stiffness = float(numerical['mass']), float(numerical['damping']), float(numerical['stiffness'])
    specimen = Specimen(model=str(rig['specimen.model']), stiffness=float(rig['specimen.stiffness']),
                        cubic_stiffness=float(rig['specimen.cubic_stiffness']))

    def rhs(t: float, state: np.ndarray) -> list[float]:
        x, v = state
        return [v, (excitation.value(t) - damping * v - stiffness * x - specimen.force(x)) / mass]

    # Adaptive steps suit the smooth drives; the pulse's end is a discontinuity the
    # step control must not jump over, hence the cap for impulses.
    max_step = 0.25 / rate if excitation.kind == 'impulse' else np.inf
    solution = solve_ivp(rhs, (0.0, float(times[-1]) if steps > 1 else 0.0), [0.0, 0.0], method='DOP853',
                         t_eval=times, rtol=1e-10, atol=1e-13, max_step=max_step)
    return np.asarray(solution.y[0])
