"""Linearised stability of the hybrid loop against the physical stiffness (paper section 5.1).

Without passivity control the loop closes ``x_N -> T(s) -> k_P -> N(s)``, so its
open loop is ``L(s) = k_P T(s) / (m s^2 + c s + k)``. The sampled loop adds a lag:
the numerical substructure holds the load-cell force over a period (zero-order
hold, about half a sample), an exact delay ``exp(-s lag)`` in the frequency domain.
:func:`delay_margin` is the paper's Fig. 10 quantity; :func:`critical_stiffness`
bisects for the stiffness where it turns negative.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

Transfer = Callable[[float], tuple[list[float], list[float]]]


def servo_transfer(*, mass: float, kp: float, ki: float, kv: float) -> Transfer:
    """Closed-loop position response of the ``servo`` model (no friction, no limits).

    ``x/x_c = Kv (Kp s + Ki) / (M s^3 + Kv s^2 + (Kv Kp + k_P) s + Kv Ki)``: the
    specimen spring acts on the armature, so the actuator depends on ``k_P``.
    """
    return lambda k_p: ([kv * kp, kv * ki], [mass, kv, kv * kp + k_p, kv * ki])


def fixed_transfer(numerator: list[float], denominator: list[float]) -> Transfer:
    """An actuator model that does not depend on the specimen (e.g. the paper's G(s))."""
    return lambda k_p: (list(numerator), list(denominator))


def critical_stiffness(actuator: Transfer, *, mass: float, damping: float, stiffness: float,
                       lag: float, low: float = 1.0, high: float = 1e6) -> float | None:
    """Smallest physical stiffness (N/m) in ``[low, high]`` whose delay margin is negative, or None.

    Bisection (geometric) on the sign of :func:`delay_margin`, so the lag is an exact
    delay; ``low`` is taken as stable.
    """
    def unstable(k_p: float) -> bool:
        return delay_margin(actuator, k_p, mass=mass, damping=damping, stiffness=stiffness, lag=lag) < 0.0

    if not unstable(high):
        return None
    if unstable(low):
        return low
    for _ in range(60):
        middle = math.sqrt(low * high)
        if unstable(middle):
            high = middle
        else:
            low = middle
    return high


def cubic_displacement_at(stiffness: float, *, k1: float, k3: float) -> float:
    """Displacement (m) where the cubic specimen's tangent stiffness 3 k3 x^2 + k1 reaches ``stiffness``."""
    return math.sqrt(max(0.0, (stiffness - k1) / (3.0 * k3)))


def delay_margin(actuator: Transfer, k_p: float, *, mass: float, damping: float, stiffness: float,
                 lag: float = 0.0, omega: np.ndarray | None = None) -> float:
    """Delay margin (s) of the open loop ``L(s) = k_P T(s) exp(-s lag) / (m s^2 + c s + k)``.

    Paper Fig. 10: the phase margin at each gain crossover divided by its frequency,
    the smallest over the crossovers; ``inf`` when ``|L| < 1`` everywhere. It turns
    negative where the closed loop loses stability. The hold lag enters as an exact
    delay here (no Pade needed in the frequency domain).
    """
    if omega is None:
        omega = np.geomspace(0.1, 2.0e4, 40000)
    num, den = actuator(k_p)
    s = 1j * omega
    loop = k_p * np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * lag) / (mass * s * s + damping * s + stiffness)
    magnitude = np.abs(loop)
    # Unwrapped from the static end (L(0) > 0, phase 0): a lag beyond a full turn must not
    # wrap back into a positive margin.
    phase = np.unwrap(np.angle(loop))
    crossings = np.nonzero(np.diff(np.sign(magnitude - 1.0)) != 0)[0]
    if crossings.size == 0:
        return math.inf
    margins = []
    for index in crossings:
        # Interpolate the crossover in log frequency.
        m0, m1 = math.log(magnitude[index]), math.log(magnitude[index + 1])
        fraction = -m0 / (m1 - m0) if m1 != m0 else 0.0
        log_w = math.log(omega[index]) + fraction * (math.log(omega[index + 1]) - math.log(omega[index]))
        crossing_phase = phase[index] + fraction * (phase[index + 1] - phase[index])
        margins.append((math.pi + crossing_phase) / math.exp(log_w))
    return min(margins)
