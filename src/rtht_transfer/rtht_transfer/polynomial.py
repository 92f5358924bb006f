"""Polynomial extrapolation delay compensation (Horiuchi et al.; Wallace et al.).

The command is the demand predicted ``delay`` seconds ahead by the polynomial of
order ``n`` (1-3) through the last ``n + 1`` demand samples. Written with Lagrange
weights, the prediction is ``sum_k c_k x_N[j - k]`` with

    c_k = prod_{m != k} (tau - t_m) / (t_k - t_m),   t_m = -m dt,

which holds for any real delay, not only whole samples (the generalisation
Wallace et al. needed for delays that are not a multiple of the time step).
Horiuchi's table is the special case ``tau = dt``.
"""

from __future__ import annotations

from collections import deque

from rtht_common.errors import ConfigError


def extrapolation_weights(order: int, delay: float, dt: float) -> list[float]:
    """Lagrange weights ``c_0 .. c_n`` of the samples ``x[j], x[j-1], ...``."""
    if order not in (1, 2, 3):
        raise ConfigError(f'polynomial.order must be 1, 2 or 3, got {order!r}')
    if not delay >= 0.0:
        raise ConfigError(f'polynomial.delay must be >= 0 s, got {delay!r}')
    nodes = [-m * dt for m in range(order + 1)]
    weights = []
    for k, t_k in enumerate(nodes):
        weight = 1.0
        for m, t_m in enumerate(nodes):
            if m != k:
                weight *= (delay - t_m) / (t_k - t_m)
        weights.append(weight)
    return weights


class PolynomialCompensator:
    """Extrapolates the demand ``delay`` ahead with a polynomial of order 1-3."""

    def __init__(self, *, order: int, delay: float, rate: float) -> None:
        self.weights = extrapolation_weights(order, delay, 1.0 / rate)
        self._history: deque[float] = deque([0.0] * (order + 1), maxlen=order + 1)

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None) -> float:
        history = self._history
        history.appendleft(x_demand)
        return sum(w * x for w, x in zip(self.weights, history, strict=True))

    def record_command(self, command: float) -> None:
        """The extrapolation does not learn from the applied command."""
