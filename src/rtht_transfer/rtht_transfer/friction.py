"""Coulomb friction compensation (paper section 2.2; Eamcharoenying et al.).

The actuator command is augmented by the force that cancels the expected
Coulomb friction, ``f_F = f_C sign(x_P')`` -- the paper's current step
``i_F = f_F / k_F`` expressed as a drive force (our ``servo`` model and a force-
controlled drive take force; divide by the drive's force constant for a current
command).

Against chatter the sign is smoothed below ``velocity_threshold``: there the
velocity that decides the direction is the demand's (where the actuator is about
to move, which also helps the armature break away from stick), through a linear
ramp ``clip(v / threshold, -1, 1)``; above the threshold the measured velocity
decides.
"""

from __future__ import annotations

from rtht_common.errors import ConfigError


class FrictionCompensator:
    """Feed-forward friction force from the encoder velocity (time enters as ``dt``)."""

    def __init__(self, *, rate: float, coulomb: float, velocity_threshold: float) -> None:
        if not coulomb >= 0.0:
            raise ConfigError(f'friction_compensation.coulomb must be >= 0 N, got {coulomb!r}')
        if not velocity_threshold > 0.0:
            raise ConfigError(
                f'friction_compensation.velocity_threshold must be > 0 m/s, got {velocity_threshold!r}')
        self.dt = 1.0 / rate
        self.coulomb = coulomb
        self.velocity_threshold = velocity_threshold
        self._x_prev: float | None = None
        self.velocity = 0.0

    def step(self, *, v_demand: float, x_feedback: float | None) -> float:
        """Friction force (N) for this step, from the latest encoder position."""
        if x_feedback is not None:
            if self._x_prev is not None:
                self.velocity = (x_feedback - self._x_prev) / self.dt
            self._x_prev = x_feedback
        velocity = self.velocity if abs(self.velocity) >= self.velocity_threshold else v_demand
        ramp = max(-1.0, min(1.0, velocity / self.velocity_threshold))
        return self.coulomb * ramp
