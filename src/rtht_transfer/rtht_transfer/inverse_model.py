"""Model-based lag compensation (paper section 2.3; du Bois et al.).

The identified actuator ``G(s) = b0 / (s^2 + a1 s + a0)`` is inverted: its poles
become zeros, and a conjugate pole pair ``p`` (``pole_factor``, default 10) times
faster keeps the compensator proper::

    C(s) = (s^2 + a1 s + a0) / b0 * p^2 a0 / (s^2 + p a1 s + p^2 a0)

so that ``C(s) G(s) = p^2 a0 / (s^2 + p a1 s + p^2 a0)``: unity static gain and the
actuator's damping ratio at ``p`` times its natural frequency. ``C`` is
discretised with Tustin's rule ``s = (2/T)(z - 1)/(z + 1)`` at the loop rate and
applied as feed-forward on the demand. For the paper's G(s) at 10 kHz this gives
its ``G^-1(z) = (76.2 z^2 - 150.7 z + 74.52) / (z^2 - 1.747 z + 0.8015)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rtht_common.errors import ConfigError


def tustin_biquad(num: Sequence[float], den: Sequence[float], rate: float) -> tuple[list[float], list[float]]:
    """Tustin discretisation of ``(n2 s^2 + n1 s + n0) / (d2 s^2 + d1 s + d0)``.

    Returns ``(b, a)`` in powers of ``z^-1`` (``b0 + b1 z^-1 + b2 z^-2`` ...), ``a[0] = 1``.
    """
    if len(num) != 3 or len(den) != 3:
        raise ConfigError('tustin_biquad needs second-order numerator and denominator')
    k = 2.0 * rate
    n2, n1, n0 = num
    d2, d1, d0 = den
    b = [n2 * k * k + n1 * k + n0, 2.0 * (n0 - n2 * k * k), n2 * k * k - n1 * k + n0]
    a = [d2 * k * k + d1 * k + d0, 2.0 * (d0 - d2 * k * k), d2 * k * k - d1 * k + d0]
    if a[0] == 0.0:
        raise ConfigError('degenerate denominator for the Tustin transform')
    return [x / a[0] for x in b], [x / a[0] for x in a]


def design_inverse(*, numerator: Sequence[float], denominator: Sequence[float], pole_factor: float,
                   rate: float) -> tuple[list[float], list[float]]:
    """``C(z)`` of the inverted second-order model (see module doc); ``(b, a)`` in ``z^-1``."""
    if len(numerator) != 1:
        raise ConfigError(f'inverse_model.numerator must be [b0], got {list(numerator)!r}')
    if len(denominator) != 3:
        raise ConfigError(f'inverse_model.denominator must be [1, a1, a0], got {list(denominator)!r}')
    lead = denominator[0]
    if lead == 0.0:
        raise ConfigError('inverse_model.denominator must start with a non-zero s^2 coefficient')
    b0 = numerator[0] / lead
    a1, a0 = denominator[1] / lead, denominator[2] / lead
    if not (b0 != 0.0 and a1 > 0.0 and a0 > 0.0 and all(map(math.isfinite, (b0, a1, a0)))):
        raise ConfigError(f'the actuator model must be stable with b0 != 0 (a1 > 0, a0 > 0); got '
                          f'b0={b0!r}, a1={a1!r}, a0={a0!r}')
    if not pole_factor > 1.0:
        raise ConfigError(f'inverse_model.pole_factor must be > 1, got {pole_factor!r}')
    gain = pole_factor * pole_factor * a0 / b0
    return tustin_biquad([gain, gain * a1, gain * a0], [1.0, pole_factor * a1, pole_factor * pole_factor * a0],
                         rate)


class InverseModelCompensator:
    """``C(z)`` applied to the displacement demand (transposed direct form II)."""

    def __init__(self, *, numerator: Sequence[float], denominator: Sequence[float], pole_factor: float,
                 rate: float) -> None:
        self.b, self.a = design_inverse(numerator=numerator, denominator=denominator,
                                        pole_factor=pole_factor, rate=rate)
        self._s1 = 0.0
        self._s2 = 0.0

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None) -> float:
        b, a = self.b, self.a
        y = b[0] * x_demand + self._s1
        self._s1 = b[1] * x_demand - a[1] * y + self._s2
        self._s2 = b[2] * x_demand - a[2] * y
        return y

    def record_command(self, command: float) -> None:
        """The inverse model does not learn from the applied command."""
