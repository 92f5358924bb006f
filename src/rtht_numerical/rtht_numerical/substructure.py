"""The numerical substructure: a mass-spring-damper driven by the interface force.

Paper section 3.2 (Table 2, Fig. 6)::

    m x_N'' + c x_N' + k x_N = f - f_P - f_D,     f_D = c_D x_N'

with ``m = 1 kg``, ``c = 10 N s/m``, ``k = 1 kN/m`` by default. One loop step
``j -> j + 1`` holds the excitation ``f(t_j)`` and the load-cell force ``f_P[j]``
(zero-order hold, as a sampled controller does) and treats the passivity damper
exactly as extra viscous damping ``c + c_D[j]`` over the step
(:class:`rtht_common.second_order.SecondOrderZOH`): the discretisation has no
truncation error for the held inputs, at 1 kHz as at 10 kHz.

The interface force the numerical substructure feels is ``f_N = f_P + f_D``
(section 2.1); :meth:`NumericalSubstructure.sample` reports it with the damper
force at the current velocity and the damper rate in force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtht_common.errors import NonFiniteError, TestAborted, require_finite
from rtht_common.second_order import SecondOrderZOH
from rtht_numerical.excitation import Excitation


@dataclass(frozen=True)
class NumericalSample:
    """What the numerical substructure publishes at one step (SI units)."""

    step: int
    x: float
    v: float
    excitation: float
    interface_force: float
    damper_force: float
    damper_rate: float = 0.0  # c_D applied over the period that ended at this sample (N s/m)
    dof_x: tuple[float, ...] = ()  # every DOF of a linear model (m); empty for the single DOF
    dof_v: tuple[float, ...] = ()  # every DOF's velocity (m/s)


class NumericalSubstructure:
    """Stepping core of the numerical substructure; time enters as the step index.

    Parameters
    ----------
    mass, damping, stiffness
        ``m`` (kg), ``c`` (N s/m), ``k`` (N/m) of Table 2.
    rate
        Loop rate (Hz); the step is ``1 / rate``.
    excitation
        The force generator ``f(t)``.
    """

    def __init__(self, *, mass: float, damping: float, stiffness: float, rate: float,
                 excitation: Excitation, displacement_limit: float = math.inf) -> None:
        self.dt = 1.0 / rate
        self.rate = rate
        self.displacement_limit = displacement_limit  # hybrid-test limit on |x_N| (m)
        self._zoh = SecondOrderZOH(mass=mass, damping=damping, stiffness=stiffness, h=self.dt)
        self.excitation = excitation
        self.step_index = 0
        self.x = 0.0
        self.v = 0.0
        self._f_physical = 0.0  # last load-cell force used (N)
        self._damper_rate = 0.0  # c_D in force (N s/m)

    def time(self) -> float:
        """Time of the current step (s)."""
        return self.step_index * self.dt

    def sample(self) -> NumericalSample:
        """State at the current step, with ``f_D = c_D x_N'`` and ``f_N = f_P + f_D``."""
        damper_force = self._damper_rate * self.v
        return NumericalSample(
            step=self.step_index,
            x=self.x,
            v=self.v,
            excitation=self.excitation.value(self.time()),
            interface_force=self._f_physical + damper_force,
            damper_force=damper_force,
            damper_rate=self._damper_rate,
        )

    def advance(self, f_physical: float, damper_rate: float) -> None:
        """Step ``j -> j + 1`` with the load-cell force ``f_P[j]`` and ``c_D[j]`` held.

        Raises :class:`NonFiniteError` (and leaves the state unchanged) when an input
        or the new state is not finite, so a bad sample never becomes a demand.
        """
        require_finite('physical feedback force f_P', f_physical)
        require_finite('passivity damper rate c_D', damper_rate)
        if damper_rate < 0.0:
            raise NonFiniteError(f'passivity damper rate c_D must be >= 0, got {damper_rate!r}')
        force = self.excitation.value(self.time()) - f_physical
        x_new, v_new = self._zoh.step(self.x, self.v, force, damper_rate)
        require_finite('numerical displacement x_N', x_new)
        require_finite('numerical velocity', v_new)
        # What the next sample reports (f_D = c_D x_N', f_N = f_P + f_D) must be finite too.
        require_finite('damper force f_D', damper_rate * v_new)
        require_finite('interface force f_N', f_physical + damper_rate * v_new)
        if abs(x_new) > self.displacement_limit:
            raise TestAborted(f'numerical substructure limit: |x_N| = {abs(x_new):.6g} m exceeds '
                              f'limits.displacement {self.displacement_limit:g} m at step {self.step_index + 1}')
        self.x, self.v = x_new, v_new
        self._f_physical = f_physical
        self._damper_rate = damper_rate
        self.step_index += 1


class DisplacementDrive:
    """Displacement-controlled mode: the demand *is* the excitation signal, in metres.

    Used to characterise the transfer system (paper section 3.3: the actuator with
    the specimen swept 0.1-50 Hz over 50 s at 2 mm) through the same graph, without
    the numerical substructure: ``x_N(t) = excitation(t)``, ``x_N' = d excitation/dt``.
    The loop still runs in lockstep and the feedback is still checked for
    finiteness; it does not act on the demand.
    """

    def __init__(self, *, rate: float, excitation: Excitation) -> None:
        self.dt = 1.0 / rate
        self.rate = rate
        self.excitation = excitation
        self.step_index = 0

    def time(self) -> float:
        """Time of the current step (s)."""
        return self.step_index * self.dt

    def sample(self) -> NumericalSample:
        """The demand of the current step (no forces: there is no numerical mass)."""
        t = self.time()
        return NumericalSample(step=self.step_index, x=self.excitation.value(t), v=self.excitation.derivative(t),
                               excitation=0.0, interface_force=0.0, damper_force=0.0)

    def advance(self, f_physical: float, damper_rate: float) -> None:
        """Next step; the feedback must still be finite."""
        require_finite('physical feedback force f_P', f_physical)
        require_finite('passivity damper rate c_D', damper_rate)
        self.step_index += 1
