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

from rtht_numerical.config import build_excitation, build_model
from rtht_numerical.ground import record_of
from rtht_rig_sim.config import build_specimen


def is_structure(numerical: Mapping[str, Any]) -> bool:
    """Whether the numerical substructure of these values is a linear model (a model file or a ground motion)."""
    return numerical['mode'] == 'hybrid' and (numerical['model'] == 'linear'
                                              or numerical['excitation.type'] == 'ground_motion')


def emulated_structure(values: Mapping[str, Mapping[str, Any]], steps: int) -> np.ndarray:
    """Every DOF's ``x`` of the monolithic structure at ``t_j = j / rate``, ``j < steps`` (rows by step, m).

    The whole structure with the physical substructure's model in it: the model file's ``M`` and ``C``
    (the numerical substructure with the file's ``m_P`` and ``c_P`` at the interface DOF), ``K_N``, and
    the restoring force of ``rig_sim``'s specimen law there (linear or cubic); the same excitation
    force (continuous in time) and ground motion (the record, linear between its points, the whole
    structure's ``-M i a_g``). Integrated with ``solve_ivp`` (DOP853, rtol 1e-10) with steps no longer
    than the record's (its kinks) or, for an impulse, a quarter sample.
    """
    # Imported here, not at the top: ``rtht run`` prints its timing line from rtht_analysis.analyze, which
    # imports this module, and scipy.integrate costs every run half a second.
    from scipy.integrate import solve_ivp

    numerical, rig = values['numerical'], values['rig_sim']
    rate = float(numerical['rate'])
    times = np.arange(steps) / rate
    model = build_model(numerical)
    excitation = build_excitation(numerical)
    ground = record_of(numerical) if numerical['excitation.type'] == 'ground_motion' else None
    specimen = build_specimen(rig)
    n, i = model.size, model.interface
    c_n, k_n = model.damping, model.numerical()[2]
    inverse = np.linalg.inv(model.mass)
    inertia = model.mass @ model.influence

    def rhs(t: float, state: np.ndarray) -> np.ndarray:
        x, v = state[:n], state[n:]
        force = model.load * excitation.value(t) - (inertia * ground.at(t) if ground is not None else 0.0)
        force = force - c_n @ v - k_n @ x
        force[i] -= specimen.force(float(x[i]))
        return np.concatenate([v, inverse @ force])

    max_step = np.inf
    if excitation.kind == 'impulse':
        max_step = 0.25 / rate
    if ground is not None:
        max_step = float(np.min(np.diff(ground.times)))
    end = float(times[-1]) if steps > 1 else 0.0
    solution = solve_ivp(rhs, (0.0, end), np.zeros(2 * n), method='DOP853', t_eval=times, rtol=1e-10, atol=1e-13,
                         max_step=max_step)
    return np.asarray(solution.y[:n]).T


def emulated_displacement(values: Mapping[str, Mapping[str, Any]], steps: int) -> np.ndarray:
    """``x`` of the emulated system at ``t_j = j / rate``, ``j < steps`` (m); the interface DOF's for a
    linear model (:func:`emulated_structure`)."""
    numerical, rig = values['numerical'], values['rig_sim']
    rate = float(numerical['rate'])
    excitation = build_excitation(numerical)
    times = np.arange(steps) / rate
    if numerical['mode'] == 'displacement':
        return np.array([excitation.value(t) for t in times])
    if is_structure(numerical):
        return emulated_structure(values, steps)[:, build_model(numerical).interface]
    from scipy.integrate import solve_ivp

    mass, damping, stiffness = float(numerical['mass']), float(numerical['damping']), float(numerical['stiffness'])
    specimen = build_specimen(rig)

    def rhs(t: float, state: np.ndarray) -> list[float]:
        x, v = state
        return [v, (excitation.value(t) - damping * v - stiffness * x - specimen.force(x)) / mass]

    # Adaptive steps suit the smooth drives; the pulse's end is a discontinuity the
    # step control must not jump over, hence the cap for impulses.
    max_step = 0.25 / rate if excitation.kind == 'impulse' else np.inf
    solution = solve_ivp(rhs, (0.0, float(times[-1]) if steps > 1 else 0.0), [0.0, 0.0], method='DOP853',
                         t_eval=times, rtol=1e-10, atol=1e-13, max_step=max_step)
    return np.asarray(solution.y[0])
