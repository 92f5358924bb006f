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
from rtht_numerical.ground import GroundRecord, record_of
from rtht_rig_sim.config import build_specimen


def is_structure(numerical: Mapping[str, Any]) -> bool:
    """Whether the numerical substructure of these values is a linear model (a model file or a ground motion)."""
    return numerical['mode'] == 'hybrid' and (numerical['model'] == 'linear'
                                              or numerical['excitation.type'] == 'ground_motion')


def emulated_structure(values: Mapping[str, Mapping[str, Any]], steps: int, *, exact: bool = True) -> np.ndarray:
    """Every DOF's ``x`` of the monolithic structure at ``t_j = j / rate``, ``j < steps`` (rows by step, m).

    The whole structure with the physical substructure's model in it: the model file's ``M`` and ``C``
    (the numerical substructure with the file's ``m_P`` and ``c_P`` at the interface DOF), ``K_N``, and
    the restoring force of ``rig_sim``'s specimen law there (linear or cubic); the same excitation
    force (continuous in time) and ground motion (the record, linear between its points, the whole
    structure's ``-M i a_g``). A linear specimen under a ground motion (or none) is a linear system
    driven by a piecewise linear input, integrated exactly (:func:`piecewise_linear_response`); the rest,
    and every case with ``exact`` False, with ``solve_ivp`` (DOP853, rtol 1e-10) with steps no longer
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
    if exact and specimen.model == 'linear' and excitation.kind in ('none', 'ground_motion'):
        stiffness = k_n.copy()
        stiffness[i, i] += specimen.stiffness
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ stiffness, -inverse @ c_n]])
        b = np.concatenate([np.zeros(n), -inverse @ inertia])
        return piecewise_linear_response(a, b, ground, times)[:, :n]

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


def piecewise_linear_response(a: np.ndarray, b: np.ndarray, ground: GroundRecord | None,
                              times: np.ndarray) -> np.ndarray:
    """The state of ``z' = A z + b a_g(t)`` from rest at ``times`` (rows), exact to rounding for the record's
    piecewise linear ``a_g`` (zero before and after it, as :meth:`GroundRecord.at`).

    The times and the record's points cut the test into intervals over which ``a_g`` is linear,
    ``a_g = u + s (t - t_a)``; across one of length ``tau`` the state moves by the exponential of the
    system with the input and its slope as states (Van Loan): ``expm([[A, b, 0], [0, 0, 1], [0, 0, 0]] tau)``
    gives ``z_b = Phi z_a + Gamma u + Lambda s``. Whole loop periods share one exponential (what the input
    adds over each is computed for all periods at once); a period that record points cut is carried piece
    by piece, each piece's exponential its own. A linear structure with a linear specimen under a ground
    motion is so integrated in a second for the benchmark's 168,673 samples, where ``solve_ivp`` (kept for
    the nonlinear specimens and the force excitations) takes ten or more; a test checks the two agree.
    """
    from scipy.linalg import expm

    size = a.shape[0]
    augmented = np.zeros((size + 2, size + 2))
    augmented[:size, :size] = a
    augmented[:size, size] = b
    augmented[size, size + 1] = 1.0
    cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def transition(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if tau not in cache:
            exponential = expm(augmented * tau)
            cache[tau] = (exponential[:size, :size], exponential[:size, size], exponential[:size, size + 1])
        return cache[tau]

    points = ground.times if ground is not None else np.zeros(0)
    values = ground.acceleration if ground is not None else np.zeros(0)
    slopes = np.diff(values) / np.diff(points) if points.size > 1 else np.zeros(0)
    period = float(times[1] - times[0]) if times.size > 1 else 0.0  # a whole period: one exponential for all
    phi, gamma, lam = transition(period)
    # What the input adds over each period from a zero state (the state's own motion is phi z): for a
    # period inside one record segment, gamma u + lam s, for all at once ...
    starts = times[:-1]
    segment = np.searchsorted(points, starts, side='right') - 1  # [T_k, T_k+1) holds t_j; -1 before the record
    inside = (segment >= 0) & (segment < points.size - 1)
    k = np.where(inside, segment, 0)
    slope = np.where(inside, slopes[k] if slopes.size else 0.0, 0.0)
    value = np.where(inside, values[k] + slope * (starts - points[k]) if points.size else 0.0, 0.0)
    added = np.outer(value, gamma) + np.outer(slope, lam)
    # ... and for a period that record points cut, piece by piece.
    first = np.searchsorted(points, starts, side='right')
    for j in np.nonzero(first < np.searchsorted(points, times[1:], side='left'))[0].tolist():
        cuts = [float(starts[j]), *points[first[j]:np.searchsorted(points, times[j + 1], side='left')].tolist(),
                float(times[j + 1])]
        w = np.zeros(size)
        for piece, (a_start, a_end) in enumerate(zip(cuts, cuts[1:], strict=False)):
            k_piece = int(first[j]) - 1 + piece
            phi_piece, gamma_piece, lam_piece = transition(a_end - a_start)
            if 0 <= k_piece < points.size - 1:
                s_piece = float(slopes[k_piece])
                u_piece = float(values[k_piece]) + s_piece * (a_start - float(points[k_piece]))
                w = phi_piece @ w + gamma_piece * u_piece + lam_piece * s_piece
            else:
                w = phi_piece @ w
        added[j] = w
    states = np.zeros((times.size, size))
    z = np.zeros(size)
    for j in range(1, times.size):
        z = phi @ z + added[j - 1]
        states[j] = z
    return states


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
