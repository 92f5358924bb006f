"""Stepping core of a linear multi-degree-of-freedom numerical substructure (no rclpy).

The numerical substructure of :mod:`rtht_numerical.structure` (``M_N, C_N, K_N``, interface
DOF ``e``) under the excitation force ``f`` (acting along ``load``), ground acceleration
``a_g`` (along the influence vector ``i``), the load-cell force ``f_P`` and the passivity
damper ``c_D`` at the interface DOF::

    M_N x'' + (C_N + c_D e e^T) x' + K_N x = load f - e f_P - M i a_g

The ground term is the *whole* structure's inertia load ``M i = (M_N + m_P e e^T) i``: the
specimen sits on the lab floor, which does not shake, so the physical substructure's mass
feels only its motion relative to the ground (which the load cell measures in ``f_P``) and its
share ``-m_P i_I a_g`` of the ground-motion load is applied at the numerical interface DOF.

One step ``j -> j + 1`` holds ``f(t_j)``, ``a_g(t_j)``, ``f_P[j]`` and ``c_D[j]`` (the same
zero-order hold as the single-DOF core, :mod:`rtht_numerical.substructure`) and is exact for
held inputs: with the state ``z = [x, x']`` and the three input columns ``B = M_N^-1 [load,
-e, -M i]`` (below the zero block), ``[[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] h)``
(Van Loan), ``z+ = Phi z + Gamma [f, f_P, a_g]``. ``A`` depends on ``c_D``, so the matrices
are computed once for ``c_D = 0`` and again whenever ``c_D`` changes (the last one is kept):
with passivity control acting that is one matrix exponential per step (of Van Loan's matrix
built once, one column changed), which ``bench/mdof_step.py`` measures.
A one-DOF model with a positive stiffness takes the single-DOF core's closed form
(:class:`rtht_common.second_order.SecondOrderZOH`), so today's test run through a one-DOF
model file is the same code path, bit for bit.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from rtht_common.errors import ConfigError, NonFiniteError, TestAborted, require_finite
from rtht_common.second_order import SecondOrderZOH
from rtht_numerical.excitation import Excitation
from rtht_numerical.ground import GroundRecord
from rtht_numerical.structure import StructureModel
from rtht_numerical.substructure import NumericalSample


class LinearSubstructure:
    """The numerical substructure of a model file; same stepping interface as
    :class:`rtht_numerical.substructure.NumericalSubstructure` (``x``, ``v`` are the interface DOF's).

    ``closed_form``: take the one-DOF closed form where it applies (False forces the matrix
    exponential, for tests of the general path).

    ``feedback_delay`` (steps, default 0): apply ``f_P[j - d]`` over ``(t_j, t_{j+1}]`` instead of
    ``f_P[j]`` (zero before the first). The RTHS benchmark's Simulink model holds the load-cell
    force of ``t_{j-1}`` over that interval (a Unit Delay ahead of its numerical substructure),
    while ``f_P[j]`` is read at ``t_{j+1}``: ``d = 2`` is its order.
    """

    def __init__(self, *, model: StructureModel, rate: float, excitation: Excitation,
                 ground: GroundRecord | None = None, displacement_limit: float = math.inf,
                 closed_form: bool = True, feedback_delay: int = 0) -> None:
        if not (isinstance(feedback_delay, int) and feedback_delay >= 0):
            raise ConfigError(f'numerical.feedback_delay must be a whole number of steps >= 0, got {feedback_delay!r}')
        self.model = model
        self.feedback_delay = feedback_delay
        self._pending: deque[float] = deque([0.0] * feedback_delay)
        self.dt = 1.0 / rate
        self.rate = rate
        self.excitation = excitation
        self.ground = ground
        self.displacement_limit = displacement_limit
        self.step_index = 0
        n = model.size
        self.size = n
        self.interface = model.interface
        m_n, c_n, k_n = model.numerical()
        self._inputs = np.column_stack([model.load, -np.eye(n)[model.interface], -(model.mass @ model.influence)])
        self._z = np.zeros(2 * n)
        self._state: list[float] = self._z.tolist()  # the same state as Python floats, for the sample and checks
        self._f_physical = 0.0
        self._damper_rate = 0.0
        self._scalar: SecondOrderZOH | None = None
        if closed_form and n == 1 and k_n[0, 0] > 0.0:
            self._scalar = SecondOrderZOH(mass=float(m_n[0, 0]), damping=float(c_n[0, 0]),
                                          stiffness=float(k_n[0, 0]), h=self.dt)
        inverse_mass = np.linalg.inv(m_n)
        # Van Loan's matrix [[A, B], [0, 0]] h for c_D = 0; a c_D changes one column of its A block.
        self._augmented = np.zeros((2 * n + 3, 2 * n + 3))
        self._augmented[:n, n:2 * n] = np.eye(n) / rate
        self._augmented[n:2 * n, :n] = -inverse_mass @ k_n / rate
        self._augmented[n:2 * n, n:2 * n] = -inverse_mass @ c_n / rate
        self._augmented[n:2 * n, 2 * n:] = inverse_mass @ self._inputs / rate
        self._damper_column = inverse_mass[:, model.interface] / rate  # M_N^-1 e h: where c_D enters A
        # scipy is imported here, not at the top: the single-DOF core's node process never needs it.
        from scipy import linalg

        self._expm = linalg.expm
        self._zero = self._discretise(0.0)
        self._last: tuple[float, tuple[np.ndarray, np.ndarray]] = (0.0, self._zero)

    # -- state -------------------------------------------------------------------------------------------
    @property
    def x(self) -> float:
        return float(self._z[self.interface])

    @property
    def v(self) -> float:
        return float(self._z[self.size + self.interface])

    @property
    def displacements(self) -> np.ndarray:
        """Every DOF's displacement (m), a copy."""
        return self._z[:self.size].copy()

    @property
    def velocities(self) -> np.ndarray:
        """Every DOF's velocity (m/s), a copy."""
        return self._z[self.size:].copy()

    def time(self) -> float:
        """Time of the current step (s)."""
        return self.step_index * self.dt

    def _ground(self, t: float) -> float:
        return 0.0 if self.ground is None else self.ground.at(t)

    def external(self, t: float) -> float:
        """External force at the interface DOF at ``t``: ``load_I f - (M i)_I a_g`` (N)."""
        return float(self._inputs[self.interface, 0] * self.excitation.value(t)
                     + self._inputs[self.interface, 2] * self._ground(t))

    def sample(self) -> NumericalSample:
        """The interface DOF's state at the current step, with ``f_D = c_D x_I'`` and ``f_N = f_P + f_D``."""
        n, state = self.size, self._state
        x, v = state[self.interface], state[n + self.interface]
        damper_force = self._damper_rate * v
        return NumericalSample(step=self.step_index, x=x, v=v, excitation=self.external(self.time()),
                               interface_force=self._f_physical + damper_force, damper_force=damper_force,
                               damper_rate=self._damper_rate, dof_x=tuple(state[:n]), dof_v=tuple(state[n:]))

    # -- stepping ----------------------------------------------------------------------------------------
    def _discretise(self, damper_rate: float) -> tuple[np.ndarray, np.ndarray]:
        n, n2 = self.size, 2 * self.size
        augmented = self._augmented
        if damper_rate:
            augmented = augmented.copy()
            augmented[n:n2, n + self.interface] -= damper_rate * self._damper_column
        exponential = self._expm(augmented)
        return exponential[:n2, :n2], exponential[:n2, n2:]

    def interface_zoh(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Gamma_I)`` at ``c_D = 0``: the step's transition and its response to a force of +1 N held at
        the interface DOF (what the linearised loop of :mod:`rtht_analysis.linear` closes through ``f_P``)."""
        phi, gamma = self._zero
        return phi, -gamma[:, 1]

    def _matrices(self, damper_rate: float) -> tuple[np.ndarray, np.ndarray]:
        if damper_rate == 0.0:
            return self._zero
        if self._last[0] != damper_rate:
            self._last = (damper_rate, self._discretise(damper_rate))
        return self._last[1]

    def advance(self, f_physical: float, damper_rate: float) -> None:
        """Step ``j -> j + 1`` with ``f_P[j]`` and ``c_D[j]`` held; a non-finite input or state raises
        :class:`NonFiniteError` and leaves the state unchanged."""
        require_finite('physical feedback force f_P', f_physical)
        require_finite('passivity damper rate c_D', damper_rate)
        if damper_rate < 0.0:
            raise NonFiniteError(f'passivity damper rate c_D must be >= 0, got {damper_rate!r}')
        t = self.time()
        force, ground = self.excitation.value(t), self._ground(t)
        measured = f_physical
        if self._pending:
            f_physical = self._pending[0]
        if self._scalar is not None:
            u = self._inputs[0, 0] * force - f_physical + self._inputs[0, 2] * ground
            x_new, v_new = self._scalar.step(float(self._z[0]), float(self._z[1]), u, damper_rate)
            z_new = np.array([x_new, v_new])
        else:
            phi, gamma = self._matrices(damper_rate)
            z_new = phi @ self._z + gamma @ np.array([force, f_physical, ground])
        state = z_new.tolist()  # the checks below on Python floats: a fraction of numpy's cost on 2n values
        if not all(map(math.isfinite, state)):
            raise NonFiniteError(f'numerical state is not finite at step {self.step_index + 1}')
        v_interface = state[self.size + self.interface]
        require_finite('damper force f_D', damper_rate * v_interface)
        require_finite('interface force f_N', f_physical + damper_rate * v_interface)
        displacements = list(map(abs, state[:self.size]))
        if max(displacements) > self.displacement_limit:
            peak = displacements.index(max(displacements))
            name = self.model.dof_names[peak] if self.model.dof_names else f'DOF {peak}'
            raise TestAborted(f'numerical substructure limit: |x| of {name} = {displacements[peak]:.6g} m exceeds '
                              f'limits.displacement {self.displacement_limit:g} m at step {self.step_index + 1}')
        self._z, self._state = z_new, state
        if self._pending:
            self._pending.popleft()
            self._pending.append(measured)
        self._f_physical = f_physical
        self._damper_rate = damper_rate
        self.step_index += 1
