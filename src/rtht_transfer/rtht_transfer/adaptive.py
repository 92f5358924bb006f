"""Adaptive time-series compensation (Chae, Kazemibidokhti and Ricles 2013), with RLS.

The command is a linear combination of the demand and its first two derivatives::

    u[j] = theta_0 x_N[j] + theta_1 T D x_N[j] + theta_2 T^2 D^2 x_N[j]

(``D`` the backward difference divided by ``dt``, ``T = 10 ms`` a scale that keeps
the three coefficients of order one). The coefficients are not designed from a
model: they are identified on line as the map from the *measured* actuator motion
to the command that produced it, ``u[j-1] ~ theta . [x_P, T D x_P, T^2 D^2 x_P][j-1]``,
by recursive least squares with forgetting factor ``lambda`` (memory about
``1 / (1 - lambda)`` samples). For a pure delay ``tau`` the answer is the Taylor
predictor ``theta ~ (1, tau/T, tau^2/(2 T^2))``; because the same difference
operators act on the demand and on the measurement, their own lag cancels.

Convergence and bounds. RLS converges to the least-squares coefficients of the
last ``~1/(1 - lambda)`` samples when the motion excites them (at least two
frequencies for three coefficients); the update is skipped while the actuator is
nearly at rest (no information, and it would wind up the covariance), the
covariance trace is capped, and the coefficients are clipped to
``theta_0 in [0.2, 5]``, ``|theta_1|, |theta_2| <= 10`` (a lead of at most ~0.1 s),
so a poorly excited or noisy test cannot produce a wild command.
"""

from __future__ import annotations

import math

from rtht_common.errors import ConfigError

TIME_SCALE = 0.01
LOWER = (0.2, -10.0, -10.0)
UPPER = (5.0, 10.0, 10.0)
_P_INITIAL = 1.0e3
_P_TRACE_MAX = 1.0e6
_MIN_MOTION = 1.0e-7  # m: below this regressor norm the step carries no information


class AdaptiveCompensator:
    """RLS-identified inverse of the actuator, applied to the demand."""

    def __init__(self, *, rate: float, forgetting: float,
                 initial: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> None:
        if not 0.9 <= forgetting <= 1.0:
            raise ConfigError(f'adaptive.forgetting must be in [0.9, 1], got {forgetting!r}')
        self.dt = 1.0 / rate
        self.forgetting = forgetting
        self.theta = list(initial)
        self._p = [[_P_INITIAL if i == j else 0.0 for j in range(3)] for i in range(3)]
        self._demand = [0.0, 0.0]    # x_N[j-1], x_N[j-2]
        self._measured = [0.0, 0.0]  # x_P[j-2], x_P[j-3]
        self._last_command: float | None = None
        self.updates = 0

    def _regressor(self, x: float, previous: list[float]) -> tuple[float, float, float]:
        scale = TIME_SCALE / self.dt
        first = x - previous[0]
        second = x - 2.0 * previous[0] + previous[1]
        return x, scale * first, scale * scale * second

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None) -> float:
        if x_feedback is not None:
            phi = self._regressor(x_feedback, self._measured)
            if self._last_command is not None:
                self._learn(phi, self._last_command)
            self._measured = [x_feedback, self._measured[0]]
        phi_demand = self._regressor(x_demand, self._demand)
        self._demand = [x_demand, self._demand[0]]
        theta = self.theta
        return theta[0] * phi_demand[0] + theta[1] * phi_demand[1] + theta[2] * phi_demand[2]

    def record_command(self, command: float) -> None:
        """The command actually applied this step (the next step learns from it)."""
        self._last_command = command

    def _learn(self, phi: tuple[float, float, float], target: float) -> None:
        if abs(phi[0]) + abs(phi[1]) + abs(phi[2]) < _MIN_MOTION:
            return
        p = self._p
        p_phi = [p[i][0] * phi[0] + p[i][1] * phi[1] + p[i][2] * phi[2] for i in range(3)]
        denominator = self.forgetting + phi[0] * p_phi[0] + phi[1] * p_phi[1] + phi[2] * p_phi[2]
        if not (math.isfinite(denominator) and denominator > 0.0):
            return  # a reading too large to learn from (it overflows the update): skip it, the estimate holds
        gain = [value / denominator for value in p_phi]
        error = target - (self.theta[0] * phi[0] + self.theta[1] * phi[1] + self.theta[2] * phi[2])
        steps = [gain[i] * error for i in range(3)]
        inverse_lambda = 1.0 / self.forgetting
        updated = [[(p[i][j] - gain[i] * p_phi[j]) * inverse_lambda for j in range(3)] for i in range(3)]
        if not (all(math.isfinite(v) for v in steps) and all(math.isfinite(v) for row in updated for v in row)):
            return  # the same: an update that is not finite is not applied
        for i in range(3):
            self.theta[i] = min(UPPER[i], max(LOWER[i], self.theta[i] + steps[i]))
        for i in range(3):
            p[i][:] = updated[i]
        trace = p[0][0] + p[1][1] + p[2][2]
        if trace > _P_TRACE_MAX:
            shrink = _P_TRACE_MAX / trace
            for row in p:
                for j in range(3):
                    row[j] *= shrink
        self.updates += 1
