"""Linearised stability of the hybrid loop against the physical stiffness (paper section 5.1).

Without passivity control the loop closes ``x_N -> T(s) -> k_P -> N(s)``, so its
characteristic polynomial is ``(m s^2 + c s + k) den_T(s) + k_P num_T(s)``. The
sampled loop adds a lag: the numerical substructure holds the load-cell force over
a period (zero-order hold, about half a sample), modelled here by a first-order
Pade delay. :func:`critical_stiffness` bisects for the stiffness at which a root
crosses into the right half plane -- the stiffness where the paper's delay margin
(Fig. 10) becomes negative.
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
    """Smallest physical stiffness (N/m) that makes the linearised loop unstable, or None."""
    numerical = np.array([mass, damping, stiffness])
    pade = (np.array([-lag / 2.0, 1.0]), np.array([lag / 2.0, 1.0]))

    def unstable(k_p: float) -> bool:
        num, den = actuator(k_p)
        num_total = np.polymul(num, pade[0])
        den_total = np.polymul(den, pade[1])
        characteristic = np.polyadd(np.polymul(numerical, den_total), k_p * num_total)
        return bool(np.max(np.roots(characteristic).real) > 0.0)

    if not unstable(high):
        return None
    if unstable(low):
        return low
    for _ in range(80):
        middle = math.sqrt(low * high)
        if unstable(middle):
            high = middle
        else:
            low = middle
    return high


def cubic_displacement_at(stiffness: float, *, k1: float, k3: float) -> float:
    """Displacement (m) where the cubic specimen's tangent stiffness 3 k3 x^2 + k1 reaches ``stiffness``."""
    return math.sqrt(max(0.0, (stiffness - k1) / (3.0 * k3)))
