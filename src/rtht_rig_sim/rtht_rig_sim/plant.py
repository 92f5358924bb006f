"""Linear plants of the transfer system and specimen: an identified transfer function, and the
RTHS benchmark's control plant (pure, no rclpy).

Both are continuous state spaces ``z' = A z + B u`` driven by the position command ``u`` (m)
held over each internal step, stepped by their exact zero-order hold (Van Loan), so the
internal rate changes nothing but the cost.

* ``transfer_function``: ``x_P = N(s)/D(s) u`` from a lab's identified numerator and
  denominator (highest power first, as ``scipy.signal`` takes them); the load cell reads the
  specimen law ``f_P(x_P)`` of the rig's ``specimen.*``.
* ``benchmark``: the control plant of the RTHS benchmark (Silva et al., MSSP 135 (2020)
  106381, section 4.2, Fig. 11, Table 2; the companion code's ``F1_input_file.m`` and the
  Simulink model's CONTROL PLANT block). A servo-valve ``G_s = a1 beta0 / (s^2 + beta1 s + beta2)``
  on the error ``gain u - x``, an actuator ``G_a = 1/(s + a3)`` whose force is reduced by the
  natural velocity feedback ``a2 s x`` (control-structure interaction), and the specimen
  ``m_e x'' + c_e x' + k_e x = F``. Combined, ``x/u`` is the 5th-order ``G_P(s)`` of the
  preprint's Eq. (21)-(22) times ``gain``. States ``z = [x, x', F, q, q']`` with ``q`` the
  servo-valve output. The load cell reads the specimen's force as the benchmark's FEEDBACK
  FORCE block computes it, ``m_e x'' + c_e x' + k_e x`` from the displacement with Simulink
  Derivative blocks, i.e. backward differences over the loop period
  (``load_cell difference``), or the actuator force ``F`` itself (``load_cell actuator``),
  which is what the differences approximate.

Units: SI (m, N, kg, s). The benchmark's Table 2 gives ``a1 beta0`` in m Pa/s and ``a2`` in
m Pa; with the servo-valve's gain on a displacement error they act as N/(m s) and N s/m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol, runtime_checkable

import numpy as np

from rtht_common.errors import ConfigError
from rtht_rig_sim.specimen import Specimen

LOAD_CELLS = ('difference', 'actuator')


@runtime_checkable
class ForceSensing(Protocol):
    """An actuator model that gives the load cell's reading itself (not the specimen law)."""

    def load_cell(self, x: float, dt: float) -> float:
        """The load-cell force (N) at the loop sample whose position is ``x`` (``dt``: loop period)."""
        ...


def zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold of ``z' = A z + B u`` over ``h``: ``(Phi, Gamma)`` by Van Loan's
    matrix exponential of ``[[A, B], [0, 0]] h``."""
    from scipy.linalg import expm

    n, m = a.shape[0], b.shape[1]
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a
    augmented[:n, n:] = b
    exponential = expm(augmented * h)
    return exponential[:n, :n], exponential[:n, n:]


class LinearPlant:
    """``z' = A z + B u``, ``x_P = C z``: a linear actuator-and-specimen model stepped by its ZOH.

    ``force_row`` (optional) is the row of the state the load cell reads (``F = force_row z``);
    without it the rig reads the specimen law. The ZOH matrices are cached for the last ``h``.
    """

    def __init__(self, *, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
        self.a = np.asarray(a, dtype=float)
        self.b = np.asarray(b, dtype=float).reshape(-1, 1)
        self.c = np.asarray(c, dtype=float).reshape(-1)
        if not (np.all(np.isfinite(self.a)) and np.all(np.isfinite(self.b)) and np.all(np.isfinite(self.c))):
            raise ConfigError('the plant model has non-finite coefficients')
        if self.a.size and np.max(np.linalg.eigvals(self.a).real) >= 0.0:
            raise ConfigError(f'the plant model is not stable: poles {np.round(np.linalg.eigvals(self.a), 3)}')
        self.z = np.zeros(self.a.shape[0])
        self.x = 0.0
        self.v = 0.0
        self._h = math.nan
        self._phi = np.eye(self.a.shape[0])
        self._gamma = np.zeros(self.a.shape[0])

    def step(self, command: float, force_feedforward: float, h: float, specimen: Specimen) -> float:
        """Advance by ``h`` with ``command`` held (a force feed-forward has no input here: ignored)."""
        return self.advance(command, force_feedforward, h, 1, specimen)

    def advance(self, command: float, force_feedforward: float, h: float, substeps: int, specimen: Specimen) -> float:
        """``substeps`` internal steps of ``h`` with ``command`` held, as one exact ZOH step of ``substeps h``.

        The ZOH is exact for a held input, so one step over the loop period is the state ``substeps`` steps
        of ``h`` reach, to rounding (the product of ``substeps`` transitions against one exponential: about
        1.5e-12 of each state's range for the benchmark's stiff plant, measured by a test), at a fifth of the
        cost with the rig's five substeps at 4096 Hz; it is also how the benchmark's own model discretises
        its plant (one ZOH a major step). ``v`` is then the mean velocity over the period, not over its last
        substep."""
        period = h * substeps
        if period != self._h:
            self._phi, gamma = zoh(self.a, self.b, period)
            self._gamma, self._h = gamma[:, 0], period
        z = self._phi @ self.z + self._gamma * command
        x = float(self.c @ z)
        self.v = (x - self.x) / period
        self.z, self.x = z, x
        return x

    def frequency_response(self, frequencies: np.ndarray) -> np.ndarray:
        """``x_P/u`` at ``frequencies`` (Hz), from the state space: ``C (j w I - A)^-1 B``."""
        eye = np.eye(self.a.shape[0])
        return np.array([self.c @ np.linalg.solve(2j * math.pi * f * eye - self.a, self.b[:, 0])
                         for f in np.asarray(frequencies, dtype=float)])


def transfer_function_plant(numerator: Sequence[float], denominator: Sequence[float]) -> LinearPlant:
    """``x_P = N(s)/D(s) u``: a strictly proper, stable transfer function (coefficients highest
    power first) in controllable canonical form."""
    num = np.atleast_1d(np.asarray(numerator, dtype=float))
    den = np.atleast_1d(np.asarray(denominator, dtype=float))
    if den.size < 2 or den[0] == 0.0 or not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ConfigError(f'actuator.transfer_function.denominator must be finite, of order >= 1, with a non-zero '
                          f'leading coefficient; got {den.tolist()}')
    num = np.trim_zeros(num, 'f') if np.any(num) else np.zeros(1)
    if num.size >= den.size:
        raise ConfigError(f'actuator.transfer_function must be strictly proper (numerator order < denominator '
                          f'order; an actuator does not answer instantly); got {num.size - 1} / {den.size - 1}')
    num, den = num / den[0], den / den[0]
    order = den.size - 1
    a = np.zeros((order, order))
    a[:-1, 1:] = np.eye(order - 1)
    a[-1, :] = -den[:0:-1]
    b = np.zeros(order)
    b[-1] = 1.0
    c = np.zeros(order)
    c[:num.size] = num[::-1]
    poles = np.roots(den)
    if np.max(poles.real) >= 0.0:
        raise ConfigError(f'actuator.transfer_function is not stable: poles {np.round(poles, 3).tolist()}')
    return LinearPlant(a=a, b=b, c=c)


@dataclass(frozen=True)
class BenchmarkPlantParameters:
    """The benchmark's control plant (Table 2 nominal values; ``F1_input_file.m``), SI units.

    ``gain``: the D/A-to-servo gain (1.0261); ``a1_beta0`` (N/(m s) per m of error), ``beta1``
    (1/s), ``beta2`` (1/s^2): servo-valve; ``a3`` (1/s): actuator; ``a2`` (N s/m): the velocity
    feedback of control-structure interaction; ``mass`` (kg), ``damping`` (N s/m), ``stiffness``
    (N/m): the experimental substructure (``c_e = 2 zeta_e sqrt(k_e m_e)``, ``zeta_e = 0.0097``).
    """

    gain: float = 1.0261
    a1_beta0: float = 2.1283e13
    a2: float = 4.2297e6
    a3: float = 3.3
    beta1: float = 425.0
    beta2: float = 9.9976e4
    mass: float = 29.13
    stiffness: float = 1190e3
    damping_ratio: float = 0.0097

    @property
    def damping(self) -> float:
        """``c_e = 2 zeta_e m_e sqrt(k_e / m_e)`` (N s/m), as ``F1_input_file.m`` derives it."""
        return 2.0 * self.damping_ratio * self.mass * math.sqrt(self.stiffness / self.mass)

    def perturbed(self, rng: np.random.Generator) -> BenchmarkPlantParameters:
        """One uncertain plant: ``a3``, ``beta1``, ``beta2`` and ``k_e`` drawn from the normal
        distributions of Table 2 (sigma 1.3, 3.3, 3.3e3, 5e4; the code's own numbers), in that
        order from ``rng``. The benchmark draws them with MATLAB's ``randn`` after ``rng('shuffle')``;
        our draws come from NumPy, so a perturbed run is one of the benchmark's distribution,
        not one of its runs."""
        stiffness = self.stiffness + 50e3 * rng.standard_normal()
        return replace(self, stiffness=stiffness, beta1=self.beta1 + 3.3 * rng.standard_normal(),
                       beta2=self.beta2 + 3.3e3 * rng.standard_normal(), a3=self.a3 + 1.3 * rng.standard_normal())

    def polynomial(self) -> tuple[float, list[float]]:
        """``(B0, [A5, ..., A0])`` of the preprint's Eq. (22): ``G_P = B0 / sum A_i s^i``
        (without ``gain``)."""
        m, c, k = self.mass, self.damping, self.stiffness
        a1b0, a2, a3, b1, b2 = self.a1_beta0, self.a2, self.a3, self.beta1, self.beta2
        return a1b0, [m, c + m * a3 + m * b1,
                      (k + c * a3 + a2) + (c + m * a3) * b1 + m * b2,
                      k * a3 + (k + c * a3 + a2) * b1 + (c + m * a3) * b2,
                      k * a3 * b1 + (k + c * a3 + a2) * b2,
                      k * a3 * b2 + a1b0]


class BenchmarkPlant(LinearPlant):
    """The benchmark's servo-valve, actuator, CSI and specimen (module docstring), ``z = [x, x', F, q, q']``."""

    def __init__(self, parameters: BenchmarkPlantParameters, *, load_cell: str = 'difference') -> None:
        if load_cell not in LOAD_CELLS:
            raise ConfigError(f'benchmark.load_cell must be one of {", ".join(LOAD_CELLS)}; got {load_cell!r}')
        p = parameters
        for name in ('a1_beta0', 'a3', 'beta1', 'beta2', 'mass', 'stiffness', 'gain'):
            if not getattr(p, name) > 0.0:
                raise ConfigError(f'benchmark.{name} must be > 0, got {getattr(p, name)!r}')
        m, c, k = p.mass, p.damping, p.stiffness
        a = np.array([[0.0, 1.0, 0.0, 0.0, 0.0],
                      [-k / m, -c / m, 1.0 / m, 0.0, 0.0],
                      [0.0, -p.a2, -p.a3, 1.0, 0.0],
                      [0.0, 0.0, 0.0, 0.0, 1.0],
                      [-p.a1_beta0, 0.0, 0.0, -p.beta2, -p.beta1]])
        b = np.array([0.0, 0.0, 0.0, 0.0, p.a1_beta0 * p.gain])
        super().__init__(a=a, b=b, c=np.array([1.0, 0.0, 0.0, 0.0, 0.0]))
        self.parameters = p
        self.load_cell_mode = load_cell
        self._x1 = 0.0  # position and its difference at the previous loop sample
        self._d1 = 0.0
        self._samples = 0

    def load_cell(self, x: float, dt: float) -> float:
        """The specimen force at this loop sample (N): the benchmark's FEEDBACK FORCE block.

        ``difference``: ``k_e x + c_e D1 + m_e D2`` with ``D1 = (x_j - x_{j-1})/dt`` and
        ``D2 = (D1_j - D1_{j-1})/dt`` (Simulink's Derivative block over the major step; both are
        0 at the first sample, as the block starts). ``actuator``: the actuator force state ``F``.
        Call once per loop sample.
        """
        p = self.parameters
        if self.load_cell_mode == 'actuator':
            return float(self.z[2])
        first = self._samples == 0
        d1 = 0.0 if first else (x - self._x1) / dt
        d2 = 0.0 if first else (d1 - self._d1) / dt
        self._x1, self._d1 = x, d1
        self._samples += 1
        return p.stiffness * x + p.damping * d1 + p.mass * d2
