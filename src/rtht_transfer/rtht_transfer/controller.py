"""A discrete feedback controller in the transfer system (pure, no rclpy).

Today's other compensators are feed-forward: they shape the command from the demand alone. This
one closes a loop on the measured position, in the shape of the RTHS benchmark's sample
controller (Silva et al., MSSP 135 (2020) 106381, section 5, Figs. 13 and 15; the companion
``controller_model.slx``)::

    y_p = G_T(z) (y_n + tau y_n')   the pre-filter on the target y_n (phase lead)
    u   = G_C(z) (y_p - x_m)        the feedback filter on the tracking error (PI)

``G_T`` and ``G_C`` are continuous transfer functions given by numerator and denominator
(highest power of s first), discretised by Tustin's method at the loop rate
(``scipy.signal.cont2discrete(..., method='bilinear')``, the ``c2dm(..., 'tustin')`` of the
benchmark's ``F2_controller.m``). The PI's integral carries the steady state. ``x_m`` is the
encoder reading at the same instant as the demand (the feedback of step ``j-1``, read at
``t_j``), which is the benchmark's order too: its controller samples ``y_n(t_j)`` and
``x_m(t_j)`` and its command is held over ``(t_j, t_{j+1}]``.

Like every compensator, the controller is stepped at every sample, selected or not (so that a
switch is possible at any step); its integral then integrates another compensator's tracking
error, which the bumpless hand-over absorbs at the switch.

``lead_time`` ``tau`` (s, default 0: the benchmark's controller) predicts the target that far
ahead to first order with the numerical substructure's own velocity ``y_n'`` (the demand's
``v``), which the graph has exactly, so no difference amplifies noise: a delay compensation in
front of the loop, ours, not the benchmark's.

Each converter of the benchmark's controller is modelled where it sits: an A/D converter before
each discrete block (saturate, then quantise) and a D/A converter after it (quantise, then
saturate), with ``quantization`` (a count, in the command's unit) and ``saturation`` (the
converters' range); 0 leaves either out. The benchmark's are 1/2^18 and 3.8 (its volts carry
metres one to one).

Benchmark defaults: ``G_C = 2 + 95/s`` (its Eq. (23)) and
``G_T = (50.8316 s + 8570.40)/(s + 8570.40)`` (its Eq. (24), with the full-precision
coefficients stored in its ``Controller_2018_6_11_15_20_29.mat``; unit static gain).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rtht_common.errors import ConfigError

#: The benchmark's sample controller (module docstring).
BENCHMARK_FEEDBACK = ((2.0, 95.0), (1.0, 0.0))
BENCHMARK_PREFILTER = ((50.83163360273612, 8570.397339444286), (1.0, 8570.397339444286))


def tustin(numerator: np.ndarray, denominator: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray,
                                                                                 np.ndarray, float]:
    """``(A, B, C, D)`` of ``N(s)/D(s)`` (proper, ``len(D) >= 2``, highest power first) discretised by
    Tustin's method at ``rate``: the controllable canonical form of ``scipy.signal.tf2ss`` and the
    bilinear transform of ``scipy.signal.cont2discrete(..., method='bilinear')``, written out with
    NumPy (a test checks them against scipy's), so that the transfer node does not import
    ``scipy.signal``: over a second of every graph's start-up.

    With ``T = 1/rate``, ``M = I - A T/2``: ``A_d = M^-1 (I + A T/2)``, ``B_d = M^-1 B T``,
    ``C_d = C M^-1``, ``D_d = D + C B_d / 2``.
    """
    num = np.trim_zeros(numerator, 'f') if np.any(numerator) else np.zeros(1)
    num, den = num / denominator[0], denominator / denominator[0]
    order = den.size - 1
    padded = np.concatenate([np.zeros(den.size - num.size), num])
    a = np.vstack([-den[1:].reshape(1, -1), np.eye(order - 1, order)])
    b = np.eye(order, 1)
    c = padded[1:].reshape(1, -1) - padded[0] * den[1:].reshape(1, -1)
    d = padded[0]
    dt = 1.0 / rate
    m = np.eye(order) - 0.5 * dt * a
    a_d = np.linalg.solve(m, np.eye(order) + 0.5 * dt * a)
    b_d = np.linalg.solve(m, dt * b)
    c_d = np.linalg.solve(m.T, c.T).T
    d_d = d + 0.5 * float((c @ b_d)[0, 0])
    return a_d, b_d[:, 0], c_d[0], float(d_d)


class DiscreteFilter:
    """A continuous transfer function ``N(s)/D(s)`` discretised by Tustin at ``rate``, as a state
    space ``w[j+1] = A w[j] + B e[j]``, ``y[j] = C w[j] + D e[j]`` (direct feed-through: the output
    of a sample depends on that sample's input, as in the benchmark's discrete blocks)."""

    def __init__(self, *, numerator: Sequence[float], denominator: Sequence[float], rate: float,
                 name: str = 'controller') -> None:
        num = np.atleast_1d(np.asarray(numerator, dtype=float))
        den = np.atleast_1d(np.asarray(denominator, dtype=float))
        if den.size < 1 or den[0] == 0.0 or not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ConfigError(f'{name}: the denominator must be finite with a non-zero leading coefficient; '
                              f'got {den.tolist()}')
        if np.trim_zeros(num, 'f').size > den.size:
            raise ConfigError(f'{name}: the transfer function must be proper (numerator order <= denominator '
                              f'order); got {num.tolist()} / {den.tolist()}')
        if not rate > 0.0:
            raise ConfigError(f'{name}: rate must be > 0 Hz, got {rate!r}')
        poles = np.roots(den) if den.size > 1 else np.zeros(0)
        if poles.size and np.max(poles.real) > 1e-12:
            raise ConfigError(f'{name}: the controller is unstable (poles {np.round(poles, 3).tolist()}); the '
                              f'benchmark refuses an unstable controller')
        if den.size == 1:
            self.a, self.b = np.zeros((0, 0)), np.zeros(0)
            self.c, self.d = np.zeros(0), float(num[-1] / den[0])
        else:
            self.a, self.b, self.c, self.d = tustin(num, den, rate)
        self.w = np.zeros(self.a.shape[0])
        # A first-order block (the benchmark's lead and PI both are) in Python floats: one product each,
        # so the same numbers as the matrix products, at a fraction of numpy's cost on 1-element arrays.
        self._scalar = (float(self.a[0, 0]), float(self.b[0]), float(self.c[0])) if self.a.shape == (1, 1) else None

    def step(self, value: float) -> float:
        """One sample: the output for input ``value``, then the state update."""
        if not self.a.size:
            return self.d * value
        if self._scalar is not None:
            a, b, c = self._scalar
            w = float(self.w[0])
            self.w[0] = a * w + b * value
            return c * w + self.d * value
        output = float(self.c @ self.w) + self.d * value
        self.w = self.a @ self.w + self.b * value
        return output


class FeedbackController:
    """The benchmark-shaped controller (module docstring): pre-filter, error, feedback filter,
    with the A/D and D/A converters around each discrete block."""

    def __init__(self, *, rate: float, feedback: tuple[Sequence[float], Sequence[float]] = BENCHMARK_FEEDBACK,
                 prefilter: tuple[Sequence[float], Sequence[float]] = BENCHMARK_PREFILTER,
                 quantization: float = 0.0, saturation: float = 0.0, lead_time: float = 0.0) -> None:
        if not (lead_time >= 0.0 and math.isfinite(lead_time)):
            raise ConfigError(f'controller.lead_time must be >= 0 s, got {lead_time!r}')
        self.lead_time = lead_time
        if not (quantization >= 0.0 and math.isfinite(quantization)):
            raise ConfigError(f'controller.quantization must be >= 0, got {quantization!r}')
        if not (saturation >= 0.0 and math.isfinite(saturation)):
            raise ConfigError(f'controller.saturation must be >= 0, got {saturation!r}')
        self.prefilter = DiscreteFilter(numerator=prefilter[0], denominator=prefilter[1], rate=rate,
                                        name='controller.prefilter')
        self.feedback = DiscreteFilter(numerator=feedback[0], denominator=feedback[1], rate=rate,
                                       name='controller.feedback')
        self.quantization = quantization
        self.saturation = saturation

    def _saturate(self, value: float) -> float:
        limit = self.saturation
        return min(max(value, -limit), limit) if limit > 0.0 else value

    def _quantise(self, value: float) -> float:
        count = self.quantization
        return round(value / count) * count if count > 0.0 else value

    def _through(self, block: DiscreteFilter, value: float) -> float:
        """A/D (saturate, quantise), the discrete block, D/A (quantise, saturate)."""
        return self._saturate(self._quantise(block.step(self._quantise(self._saturate(value)))))

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None) -> float:
        """Command of one sample from the target ``x_demand`` and the measured ``x_feedback`` (m)."""
        target = self._through(self.prefilter, x_demand + self.lead_time * v_demand)
        measured = 0.0 if x_feedback is None else x_feedback
        return self._through(self.feedback, target - measured)

    def record_command(self, command: float) -> None:
        """Nothing to learn: the controller's state is its own."""
