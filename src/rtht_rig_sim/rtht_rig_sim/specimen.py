"""Physical substructure (specimen) force laws, SI units.

* ``linear``: ``f_P = k_L x`` (paper section 4: ``K_L`` = 2.13 kN/m and 20 kN/m).
* ``cubic``: the paper's fitted spring pair (section 3.2)
  ``f_P[N] = 0.0014 x[mm]^3 + 2.13 x[mm]``. With ``x[mm] = 1000 x[m]`` this is
  ``f_P = k3 x^3 + k1 x`` with ``k3 = 0.0014e9 = 1.4e6 N/m^3`` and
  ``k1 = 2.13e3 N/m``; the tangent stiffness ``k_P = 3 k3 x^2 + k1`` is the paper's
  ``0.0042 x[mm]^2 + 2.13`` N/mm.
"""

from __future__ import annotations

from dataclasses import dataclass

from rtht_common.errors import ConfigError

#: Paper section 3.2 coefficients converted to SI (N/m^3 and N/m).
PAPER_CUBIC_K3 = 0.0014 * 1e9
PAPER_CUBIC_K1 = 2.13 * 1e3
MODELS = ('linear', 'cubic')


@dataclass(frozen=True)
class Specimen:
    """Static force law of the specimen; ``cubic_stiffness`` is used by ``cubic`` only."""

    model: str = 'linear'
    stiffness: float = PAPER_CUBIC_K1
    cubic_stiffness: float = PAPER_CUBIC_K3

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ConfigError(f'specimen.model must be one of {", ".join(MODELS)}; got {self.model!r}')

    def force(self, x: float) -> float:
        """Specimen force at displacement ``x`` (m), in N."""
        if self.model == 'linear':
            return self.stiffness * x
        return (self.cubic_stiffness * x * x + self.stiffness) * x

    def tangent_stiffness(self, x: float) -> float:
        """``d f_P / d x`` at ``x`` (N/m)."""
        if self.model == 'linear':
            return self.stiffness
        return 3.0 * self.cubic_stiffness * x * x + self.stiffness
