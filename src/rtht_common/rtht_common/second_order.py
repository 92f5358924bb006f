"""Exact zero-order-hold discretisation of a damped second-order system.

The system is ``m x'' + c x' + k x = u`` with ``u`` held constant over a step of
length ``h`` (zero-order hold). With ``k > 0`` the forced response is written
about the static equilibrium ``x_s = u / k``::

    [x, v](h) = [x_s, 0] + Phi(h) ([x, v](0) - [x_s, 0])

where ``Phi(h) = expm(A h)`` and ``A = [[0, 1], [-k/m, -c/m]]``. This is the exact
solution for a held input (no truncation error), so the discretisation is exact
at any rate; it is the scheme used for the numerical substructure of the paper
(section 3.2, N(s) = 1 / (m s^2 + c s + k)) and for the identified actuator model
G(s) of section 2.3.

``Phi`` is evaluated in closed form with the eigenvalues ``-sigma +- sqrt(q)``,
``sigma = c / (2 m)``, ``q = sigma^2 - k/m``: ``expm(A h) = exp(-sigma h)
[C I + S (A + sigma I)]`` with ``C = cosh(sqrt(q) h)``, ``S = sinh(sqrt(q) h) /
sqrt(q)`` for ``q > 0`` (cos/sin for ``q < 0``), and a series for ``q h^2`` near 0
(critical damping). Plain floats: this runs once per sample and is ~15x faster
than numpy for a 2x2 system.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtht_common.errors import ConfigError


def _decayed_c_s(sigma: float, w0sq: float, h: float) -> tuple[float, float]:
    """Return ``exp(-sigma h) * (C, S)``, C = cosh(r h), S = sinh(r h) / r, r = sqrt(sigma^2 - w0^2).

    Overdamped (``q > 0``) it is written with the two real exponentials
    ``exp(-(sigma -+ r) h)``, ``sigma - r = w0^2 / (sigma + r)``, so that a very large
    damping (a big passivity damper rate) neither overflows nor loses precision.
    """
    q = sigma * sigma - w0sq
    z = q * h * h
    if abs(z) < 1e-6:
        # Series in z: C = 1 + z/2 + z^2/24, S = h (1 + z/6 + z^2/120).
        decay = math.exp(-sigma * h)
        return decay * (1.0 + z / 2.0 + z * z / 24.0), decay * h * (1.0 + z / 6.0 + z * z / 120.0)
    if q > 0.0:
        r = math.sqrt(q)
        slow = math.exp(-w0sq / (sigma + r) * h)
        fast = math.exp(-(sigma + r) * h)
        return 0.5 * (slow + fast), (slow - fast) / (2.0 * r)
    w = math.sqrt(-q)
    decay = math.exp(-sigma * h)
    return decay * math.cos(w * h), decay * math.sin(w * h) / w


@dataclass(frozen=True)
class StepMatrices:
    """``Phi`` of one step, stored by element (row-major)."""

    p11: float
    p12: float
    p21: float
    p22: float


def transition(*, mass: float, damping: float, stiffness: float, h: float) -> StepMatrices:
    """State-transition matrix ``expm(A h)`` of ``m x'' + c x' + k x = 0``."""
    sigma = damping / (2.0 * mass)
    w0sq = stiffness / mass
    cc, ss = _decayed_c_s(sigma, w0sq, h)
    # expm(A h) = exp(-sigma h) [C I + S (A + sigma I)], A + sigma I = [[sigma, 1], [-w0^2, -sigma]].
    return StepMatrices(
        p11=cc + ss * sigma,
        p12=ss,
        p21=-ss * w0sq,
        p22=cc - ss * sigma,
    )


class SecondOrderZOH:
    """Exact ZOH stepping of ``m x'' + c x' + k x = u`` with a fixed step ``h``.

    Parameters
    ----------
    mass, damping, stiffness
        ``m`` (kg, > 0), ``c`` (N s/m, >= 0), ``k`` (N/m, > 0). ``k > 0`` is required
        by the equilibrium form of the solution (a free mass is not a substructure
        of this test).
    h
        Step length (s, > 0).

    The transition matrix is cached per damping value, so a varying damping (the
    passivity damper ``c + c_D``) costs one closed-form evaluation per change.
    """

    def __init__(self, *, mass: float, damping: float, stiffness: float, h: float) -> None:
        if not (mass > 0.0 and math.isfinite(mass)):
            raise ConfigError(f'mass must be > 0 and finite, got {mass!r}')
        if not (stiffness > 0.0 and math.isfinite(stiffness)):
            raise ConfigError(f'stiffness must be > 0 and finite, got {stiffness!r}')
        if not (damping >= 0.0 and math.isfinite(damping)):
            raise ConfigError(f'damping must be >= 0 and finite, got {damping!r}')
        if not (h > 0.0 and math.isfinite(h)):
            raise ConfigError(f'step must be > 0 and finite, got {h!r}')
        self.mass = mass
        self.damping = damping
        self.stiffness = stiffness
        self.h = h
        self._cached_damping = damping
        self._phi = transition(mass=mass, damping=damping, stiffness=stiffness, h=h)

    def step(self, x: float, v: float, u: float, extra_damping: float = 0.0) -> tuple[float, float]:
        """Advance ``(x, v)`` by one step with input ``u`` (N) held.

        ``extra_damping`` (N s/m, >= 0) is added to ``c`` for this step: it is how
        the passivity damper ``f_D = c_D x'`` acts, treated exactly rather than as a
        lagged force so that large ``c_D`` cannot destabilise the integration.
        """
        total = self.damping + extra_damping
        if total != self._cached_damping:
            self._phi = transition(mass=self.mass, damping=total, stiffness=self.stiffness, h=self.h)
            self._cached_damping = total
        phi = self._phi
        x_static = u / self.stiffness
        dx = x - x_static
        return x_static + phi.p11 * dx + phi.p12 * v, phi.p21 * dx + phi.p22 * v
