"""The trivial plant of the skeleton driver (pure): a first-order actuator on a linear spring.

Replace this module with your hardware: ``apply(command)`` writes the position command to the
servo controller, and ``read()`` samples the encoder and the load cell.

The actuator follows its command with the lag x' = (u - x) / tau, stepped exactly over one loop
period T with the command held (zero-order hold): x_{j+1} = a x_j + (1 - a) u_j, a = exp(-T / tau).
The specimen is a linear spring, f_P = k x_P. SI units: m, N, s, N/m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Reading:
    """What the sensors read at the end of a period: encoder position (m) and load-cell force (N)."""

    x: float
    f: float


class LagPlant:
    """First-order actuator (time constant ``tau``, s) on a spring (``stiffness``, N/m), period ``period`` (s)."""

    def __init__(self, *, tau: float, stiffness: float, period: float) -> None:
        if not (tau > 0.0 and period > 0.0 and math.isfinite(stiffness)):
            raise ValueError(f'tau and period must be > 0 s and the stiffness finite; got {tau}, {period}, {stiffness}')
        self.decay = math.exp(-period / tau)
        self.stiffness = stiffness
        self.x = 0.0

    def apply(self, command: float) -> Reading:
        """Hold ``command`` (m) over one period; the reading at its end."""
        self.x = self.decay * self.x + (1.0 - self.decay) * command
        return self.read()

    def read(self) -> Reading:
        return Reading(x=self.x, f=self.stiffness * self.x)
