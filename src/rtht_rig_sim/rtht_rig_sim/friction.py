"""Sliding friction on the servo armature beyond Coulomb: Stribeck and LuGre (pure).

Paper section 3.3: the rig's friction is "more complex than a Coulomb model", and the phase
lag at 0.5 mm stays markedly higher than at 2 mm even with Coulomb friction compensation
(Fig. 7). Two standard laws reproduce that kind of behaviour (SI units, ``v`` the armature
velocity):

* **Stribeck** (static/kinetic with a viscous term): while sliding
  ``F(v) = (F_C + (F_S - F_C) exp(-(v / v_S)^2)) sign(v) + sigma_2 v``; at rest the armature
  sticks until the net force exceeds the static level ``F_S`` (break-away). The drop from
  ``F_S`` to ``F_C`` as it starts to slide is what makes stick-slip.
* **LuGre** (Canudas de Wit, Olsson, Astrom and Lischinsky, IEEE TAC 40(3), 1995): the
  contact is a bristle of average deflection ``z``::

      dz/dt = v - sigma_0 |v| z / g(v),   g(v) = F_C + (F_S - F_C) exp(-(v / v_S)^2)
      F = sigma_0 z + sigma_1 dz/dt + sigma_2 v

  Below break-away the bristles deflect elastically (pre-sliding displacement ``~ F / sigma_0``:
  a small, spring-like motion with hysteresis); in steady sliding ``z -> g(v) sign(v) / sigma_0``
  and ``F -> g(v) sign(v) + sigma_2 v``, the Stribeck curve. The bristle equation is stiff
  (``sigma_0 |v| / g(v)`` reaches 1e5-1e6 1/s); :meth:`LuGre.step` integrates it exactly over
  an internal step with ``v`` held (it is linear in ``z`` then), so it is stable at any step.

The Coulomb law stays in :class:`rtht_rig_sim.actuator.ServoActuator` unchanged (with its
Karnopp stick band).
"""

from __future__ import annotations

import math

from rtht_common.errors import ConfigError

FRICTION_MODELS = ('coulomb', 'stribeck', 'lugre')


def stribeck_level(v: float, coulomb: float, static: float, stribeck_velocity: float) -> float:
    """``g(v) = F_C + (F_S - F_C) exp(-(v / v_S)^2)`` (N): the sliding friction level at speed ``v``."""
    return coulomb + (static - coulomb) * math.exp(-(v / stribeck_velocity) ** 2)


class Stribeck:
    """Static, Coulomb and viscous friction with the Stribeck drop, and a stick phase (Karnopp)."""

    def __init__(self, *, coulomb: float, static: float, stribeck_velocity: float, viscous: float) -> None:
        _check(coulomb=coulomb, static=static, stribeck_velocity=stribeck_velocity, viscous=viscous)
        self.coulomb = coulomb
        self.static = static
        self.stribeck_velocity = stribeck_velocity
        self.viscous = viscous

    def sliding(self, v: float) -> float:
        """Friction force (N, opposing ``v``) while sliding."""
        return (math.copysign(stribeck_level(v, self.coulomb, self.static, self.stribeck_velocity), v)
                + self.viscous * v)


class LuGre:
    """The LuGre bristle model; :meth:`step` advances ``z`` over one internal step and gives ``F``."""

    def __init__(self, *, coulomb: float, static: float, stribeck_velocity: float, viscous: float,
                 bristle_stiffness: float, bristle_damping: float) -> None:
        _check(coulomb=coulomb, static=static, stribeck_velocity=stribeck_velocity, viscous=viscous)
        if not (bristle_stiffness > 0.0 and bristle_damping >= 0.0):
            raise ConfigError('friction.bristle_stiffness must be > 0 N/m and friction.bristle_damping >= 0 N s/m')
        if coulomb <= 0.0:
            raise ConfigError('friction.model lugre needs friction.coulomb > 0 N')
        self.coulomb = coulomb
        self.static = static
        self.stribeck_velocity = stribeck_velocity
        self.viscous = viscous
        self.sigma0 = bristle_stiffness
        self.sigma1 = bristle_damping
        self.z = 0.0  # average bristle deflection (m)

    def step(self, v: float, h: float) -> float:
        """Advance ``z`` by ``h`` (s) with the velocity ``v`` held; return the friction force (N).

        With ``v`` held, ``dz/dt = v - a z`` with ``a = sigma_0 |v| / g(v)``: the exact solution
        relaxes ``z`` towards ``v / a`` with the rate ``a``; ``dz/dt`` over the step is the mean
        ``(z_1 - z_0) / h``.
        """
        z0 = self.z
        if v == 0.0:
            z1 = z0
        else:
            rate = self.sigma0 * abs(v) / stribeck_level(v, self.coulomb, self.static, self.stribeck_velocity)
            steady = v / rate
            z1 = steady + (z0 - steady) * math.exp(-rate * h)
        self.z = z1
        return self.sigma0 * z1 + self.sigma1 * (z1 - z0) / h + self.viscous * v


def _check(*, coulomb: float, static: float, stribeck_velocity: float, viscous: float) -> None:
    if not (coulomb >= 0.0 and static >= coulomb):
        raise ConfigError(f'friction.static ({static:g} N) must be >= friction.coulomb ({coulomb:g} N) >= 0')
    if not stribeck_velocity > 0.0:
        raise ConfigError(f'friction.stribeck_velocity must be > 0 m/s, got {stribeck_velocity!r}')
    if not viscous >= 0.0:
        raise ConfigError(f'friction.viscous must be >= 0 N s/m, got {viscous!r}')
