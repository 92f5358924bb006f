"""Excitation force ``f`` applied to the numerical substructure (paper sections 4, 5).

Kinds: ``none``; ``step`` (``f = A`` for ``t >= 0``, paper Fig. 9 and 13); ``impulse``
(rectangular pulse of height ``A`` and width ``pulse_width``, Fig. 14); ``sine``
(``A sin(2 pi f t)``, Fig. 16 and 17); ``sweep``: linear chirp from ``f_start`` to
``f_end`` over ``sweep_duration`` with phase
``phi(t) = 2 pi (f0 t + (f1 - f0) t^2 / (2 T))``, continuing phase-continuously at
``f_end`` after ``T`` (section 5.1: 15 N, 0.1 -> 50 Hz over 50 s); ``ground_motion``: no force (the
record of :mod:`rtht_numerical.ground` drives the structure through its base instead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtht_common.errors import ConfigError

KINDS = ('none', 'step', 'impulse', 'sine', 'sweep', 'ground_motion')


@dataclass(frozen=True)
class Excitation:
    """Force generator evaluated at a given time ``t`` (s); amplitude in N."""

    kind: str = 'none'
    amplitude: float = 0.0
    frequency: float = 1.0
    f_start: float = 0.1
    f_end: float = 50.0
    sweep_duration: float = 50.0
    pulse_width: float = 0.01

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f'excitation.type must be one of {", ".join(KINDS)}; got {self.kind!r}')
        if self.kind == 'sweep' and not self.sweep_duration > 0.0:
            raise ConfigError('excitation.sweep_duration must be > 0 s for a sweep')
        if self.kind == 'impulse' and not self.pulse_width > 0.0:
            raise ConfigError('excitation.pulse_width must be > 0 s for an impulse')

    def value(self, t: float) -> float:
        """Excitation force at time ``t`` (N)."""
        kind = self.kind
        if kind in ('none', 'ground_motion'):
            return 0.0
        if kind == 'step':
            return self.amplitude if t >= 0.0 else 0.0
        if kind == 'impulse':
            return self.amplitude if 0.0 <= t < self.pulse_width else 0.0
        if kind == 'sine':
            return self.amplitude * math.sin(2.0 * math.pi * self.frequency * t)
        return self.amplitude * math.sin(self.sweep_phase(t))

    def derivative(self, t: float) -> float:
        """Time derivative of :meth:`value` at ``t`` (0 for the piecewise-constant kinds)."""
        kind = self.kind
        if kind == 'sine':
            omega = 2.0 * math.pi * self.frequency
            return self.amplitude * omega * math.cos(omega * t)
        if kind == 'sweep':
            return (self.amplitude * math.cos(self.sweep_phase(t))
                    * 2.0 * math.pi * self.instantaneous_frequency(t))
        return 0.0

    def sweep_phase(self, t: float) -> float:
        """Phase of the linear chirp at ``t`` (rad)."""
        f0, f1, duration = self.f_start, self.f_end, self.sweep_duration
        if t <= duration:
            return 2.0 * math.pi * (f0 * t + (f1 - f0) * t * t / (2.0 * duration))
        end_phase = 2.0 * math.pi * (f0 + f1) * duration / 2.0
        return end_phase + 2.0 * math.pi * f1 * (t - duration)

    def instantaneous_frequency(self, t: float) -> float:
        """Frequency of the drive at ``t`` (Hz); 0 for non-periodic kinds."""
        if self.kind == 'sine':
            return self.frequency
        if self.kind == 'sweep':
            if t >= self.sweep_duration:
                return self.f_end
            return self.f_start + (self.f_end - self.f_start) * t / self.sweep_duration
        return 0.0
