"""Energy observer and variable virtual damper of paper section 2.1.

Energies (J)::

    e_P = int f_P x_P' dt            (physical substructure)
    e_N = int f_N x_N' dt = int (f_P + f_D) x_N' dt   (numerical substructure)
    delta_e = e_P - e_N              (energy added by the transfer system)

Damper rate (N s/m), with the user gain ``b`` (N s/(J m))::

    c_D = b delta_e   if delta_e > 0,   else 0

Discretisation (documented choice). ``e_P`` is the work ``int f_P dx_P`` summed over
the encoder increments: ``e_P += (f_P[j] + f_P[j-1]) / 2 (x_P[j] - x_P[j-1])``, the
mean load-cell force over the period times the displacement over it -- exactly the
work on a linear spring along the sampled path, whatever the rate. The velocity
``x_P'`` is only *reported* (``EnergySample.velocity_physical``): the backward
difference ``(x_P[j] - x_P[j-1]) / dt``, optionally smoothed by a first-order low-pass
of cut-off ``velocity_cutoff`` Hz (exact ZOH pole ``exp(-2 pi f_c dt)``; 0 = no
filter). The filter never enters the work integral: a filtered velocity lags the
motion, and its product with the force would book a spurious energy (measured: a
50 Hz cut-off on an ideal actuator reported about as much as a real 3 ms delay).
``e_N`` integrates the power ``(f_P + f_D) x_N'``, sampled at the same instants, by
the trapezoidal rule over each period ``(t_{j-1}, t_j]``. The damper rate changes at
the samples (``c_D[j-1]`` acts over that period), so both ends of the trapezoid use
the damper force of the rate in force over the period: ``c_D[j-1] x_N'[j-1]`` at the
start and the reported ``f_D[j] = c_D[j-1] x_N'[j]`` at the end. Using the previous
period's rate at the start instead lags the damper's work by one sample, which at
1 kHz with large ``b`` was enough to sustain a limit cycle (measured). With an ideal
actuator (``x_P = x_N`` at the samples) the two
agree to second order in ``dt``, so ``delta_e`` measures the transfer system,
not the discretisation. The load-cell ``f_P`` is used in both integrals, as in the
paper's second form of ``e_N``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from rtht_common.errors import ConfigError, NonFiniteError, TestAborted


@dataclass(frozen=True)
class EnergySample:
    """Observer output at one step (SI units)."""

    e_physical: float
    e_numerical: float
    delta_e: float
    velocity_physical: float
    #: PO/PC only: the part of ``delta_e`` its clip could not plan to dissipate this step (J), left in
    #: ``delta_e`` for the next; 0 under the paper's law.
    carried_energy: float = 0.0


class EnergyObserver:
    """Integrates ``e_P`` and ``e_N`` sample by sample (time enters as ``dt``)."""

    def __init__(self, *, rate: float, velocity_cutoff: float = 0.0) -> None:
        if not rate > 0.0:
            raise ConfigError(f'rate must be > 0 Hz, got {rate!r}')
        if not velocity_cutoff >= 0.0:
            raise ConfigError(f'velocity_cutoff must be >= 0 Hz, got {velocity_cutoff!r}')
        self.dt = 1.0 / rate
        self._pole = math.exp(-2.0 * math.pi * velocity_cutoff * self.dt) if velocity_cutoff > 0.0 else 0.0
        self.e_physical = 0.0
        self.e_numerical = 0.0
        self._started = False
        self._x_prev = 0.0
        self._f_prev = 0.0
        self._v_filtered = 0.0
        self._v_numerical_prev = 0.0
        self._damper_rate_in_force = 0.0

    def update(self, *, x_physical: float, f_physical: float, v_numerical: float,
               f_damper: float, applied_damper_rate: float | None = None) -> EnergySample:
        """Add one sample: encoder ``x_P`` (m), load cell ``f_P`` (N), ``x_N'`` (m/s), ``f_D`` (N).

        ``applied_damper_rate`` is the ``c_D`` the numerical substructure applied over the period that
        ended at this sample, as it echoes it in ``numerical_state``; None takes the rate last
        given to :meth:`set_damper_rate` (in lockstep the two are the same number; in real time
        the numerical substructure may have applied an older one, and its echo is the truth).
        """
        applied = self._damper_rate_in_force if applied_damper_rate is None else applied_damper_rate
        for name, value in (('x_P', x_physical), ('f_P', f_physical), ('x_N velocity', v_numerical),
                            ('f_D', f_damper), ('c_D', applied)):
            if not math.isfinite(value):
                raise NonFiniteError(f'energy observer input {name} is not finite ({value!r})')
        p_numerical = (f_physical + f_damper) * v_numerical
        e_physical, e_numerical = self.e_physical, self.e_numerical
        if not self._started:
            # First sample: the test starts at rest, nothing has been integrated yet.
            velocity = 0.0
        else:
            increment = x_physical - self._x_prev
            velocity = self._pole * self._v_filtered + (1.0 - self._pole) * increment / self.dt
            e_physical += 0.5 * (f_physical + self._f_prev) * increment
            v_prev = self._v_numerical_prev
            p_start = (self._f_prev + applied * v_prev) * v_prev
            e_numerical += 0.5 * (p_start + p_numerical) * self.dt
        if not (math.isfinite(e_physical) and math.isfinite(e_numerical) and math.isfinite(velocity)
                and math.isfinite(e_physical - e_numerical)):
            # Finite inputs so large that the energies overflow: refused, the state unchanged.
            raise NonFiniteError(f'energy observer overflow: x_P = {x_physical!r} m, f_P = {f_physical!r} N '
                                 f'give non-finite energies')
        self._started = True
        self.e_physical, self.e_numerical = e_physical, e_numerical
        self._v_filtered = velocity
        self._x_prev = x_physical
        self._f_prev = f_physical
        self._v_numerical_prev = v_numerical
        return EnergySample(e_physical=self.e_physical, e_numerical=self.e_numerical,
                            delta_e=self.e_physical - self.e_numerical, velocity_physical=velocity)

    def set_damper_rate(self, damper_rate: float) -> None:
        """Tell the observer the ``c_D`` the numerical substructure will apply next period."""
        self._damper_rate_in_force = damper_rate


def checked_gain(gain: float) -> float:
    """``b`` (N s/(J m)) if finite and >= 0, else :class:`ConfigError` saying so."""
    if not (math.isfinite(gain) and gain >= 0.0):
        raise ConfigError(f'b must be finite and >= 0 N s/(J m), got {gain!r}')
    return gain


def check_energy(delta_e: float, limit: float) -> None:
    """The hybrid-test limit on ``delta_e`` (J): :class:`TestAborted` beyond ``limit``."""
    if delta_e > limit:
        raise TestAborted(f'energy limit: delta_e = {delta_e:.6g} J exceeds limits.delta_e {limit:g} J')


def damper_rate(delta_e: float, gain: float) -> float:
    """Passivity law: ``c_D = b delta_e`` for ``delta_e > 0``, else 0 (N s/m)."""
    return gain * delta_e if delta_e > 0.0 else 0.0


class PassivityController:
    """Observer plus damper law; the gain and the enable switch change at run time.

    A change of ``gain`` or ``enabled`` takes effect at the next :meth:`update`.
    The observer integrates whether or not the controller is enabled, so the energy
    trace is recorded for uncontrolled tests too.
    """

    def __init__(self, *, rate: float, gain: float, enabled: bool = True,
                 velocity_cutoff: float = 0.0, delta_e_limit: float = math.inf,
                 damper_rate_limit: float = math.inf) -> None:
        self.observer = EnergyObserver(rate=rate, velocity_cutoff=velocity_cutoff)
        self.set_gain(gain)
        self.enabled = enabled
        self.delta_e_limit = delta_e_limit
        self.damper_rate_limit = damper_rate_limit

    def set_gain(self, gain: float) -> None:
        """Set ``b`` (N s/(J m)); must be finite and >= 0."""
        self.gain = checked_gain(gain)

    @property
    def gain_in_force(self) -> float:
        """The gain acting now: ``b`` when enabled, else 0."""
        return self.gain if self.enabled else 0.0

    def update(self, *, x_physical: float, f_physical: float, v_numerical: float,
               f_damper: float, applied_damper_rate: float | None = None) -> tuple[EnergySample, float]:
        """One step of the observer (``applied_damper_rate``: the applied ``c_D``, see
        :meth:`EnergyObserver.update`); returns the energies and the new ``c_D``.

        Hybrid-test limits: :class:`TestAborted` when ``delta_e`` exceeds ``delta_e_limit``
        (J: far more spurious energy than the test can hold) or ``c_D`` would exceed
        ``damper_rate_limit`` (N s/m: the damper would dominate the numerical substructure).
        """
        sample = self.observer.update(x_physical=x_physical, f_physical=f_physical,
                                      v_numerical=v_numerical, f_damper=f_damper,
                                      applied_damper_rate=applied_damper_rate)
        rate = damper_rate(sample.delta_e, self.gain_in_force)
        check_energy(sample.delta_e, self.delta_e_limit)
        if rate > self.damper_rate_limit:
            raise TestAborted(f'damper limit: c_D = {rate:.6g} N s/m exceeds limits.damper_rate '
                              f'{self.damper_rate_limit:g} N s/m')
        self.observer.set_damper_rate(rate)
        return sample, rate


def po_pc_rate(delta_e: float, v_numerical: float, dt: float, *, dead_band: float,
               max_rate: float) -> tuple[float, float]:
    """Passivity controller of the time-domain approach: ``(alpha, carried)`` for one step.

    Hannaford and Ryu (2002) observe the energy into a port, ``E_obs(n) = dT sum f(k) v(k)``, and when
    it turns negative (the port has produced energy) apply the damper ``alpha(n) = -E_obs(n) / (dT v(n)^2)``,
    which dissipates the excess over the next period. The port here is the transfer system's, as the
    paper's observer sees it (section 2.1): the energy it has produced is ``delta_e = e_P - e_N``, so
    ``E_obs = -delta_e``, and ``e_N`` already books the damper's own work (its ``f_D``), as HR's
    observer books ``alpha v^2``. Hence (N s/m)::

        alpha = delta_e / (dT v_N^2)   if delta_e > dead_band,   else 0

    clipped at ``max_rate`` (``v_N`` near zero asks for an unbounded damper). What the clip cannot
    dissipate, ``carried = delta_e - max_rate v_N^2 dT`` (J), stays in ``delta_e`` and is asked for
    again at the next step.
    """
    if not delta_e > dead_band:
        return 0.0, 0.0
    demand = delta_e / dt
    power_per_rate = v_numerical * v_numerical  # W per (N s/m)
    if power_per_rate * max_rate > demand:
        return demand / power_per_rate, 0.0
    return max_rate, delta_e - max_rate * power_per_rate * dt


class TimeDomainPassivity:
    """Time-domain passivity (PO/PC, Hannaford and Ryu 2002) on the paper's observer: no gain to choose.

    The same observer, port and energies as :class:`PassivityController`; the damper rate is
    :func:`po_pc_rate` instead of ``b delta_e``, applied over the next period as ``c_D`` is. ``b`` is
    accepted (and validated) but not used; ``enabled`` switches the damper off as it does for the
    paper's law. The hybrid-test limits are the same: ``max_rate`` must stay below
    ``damper_rate_limit``, so that the clip acts before the abort would.
    """

    def __init__(self, *, rate: float, dead_band: float, max_rate: float, gain: float = 0.0,
                 enabled: bool = True, velocity_cutoff: float = 0.0, delta_e_limit: float = math.inf,
                 damper_rate_limit: float = math.inf) -> None:
        if not (math.isfinite(dead_band) and dead_band >= 0.0):
            raise ConfigError(f'po_pc.dead_band must be finite and >= 0 J, got {dead_band!r}')
        if not (math.isfinite(max_rate) and max_rate > 0.0):
            raise ConfigError(f'po_pc.max_rate must be finite and > 0 N s/m, got {max_rate!r}')
        if max_rate > damper_rate_limit:
            raise ConfigError(f'po_pc.max_rate {max_rate:g} N s/m exceeds limits.damper_rate '
                              f'{damper_rate_limit:g} N s/m: the test would abort before the clip acts')
        self.observer = EnergyObserver(rate=rate, velocity_cutoff=velocity_cutoff)
        self.dead_band = dead_band
        self.max_rate = max_rate
        self.enabled = enabled
        self.delta_e_limit = delta_e_limit
        self.damper_rate_limit = damper_rate_limit
        self.gain = 0.0
        self.set_gain(gain)

    def set_gain(self, gain: float) -> None:
        """Validate ``b`` as the paper's law does; PO/PC does not use it."""
        self.gain = checked_gain(gain)

    @property
    def gain_in_force(self) -> float:
        """No gain acts under PO/PC: 0 (the ``gain`` field of the ``energy`` messages)."""
        return 0.0

    def update(self, *, x_physical: float, f_physical: float, v_numerical: float,
               f_damper: float, applied_damper_rate: float | None = None) -> tuple[EnergySample, float]:
        """One step: the energies (with the clip's ``carried_energy``) and the new ``c_D = alpha``."""
        sample = self.observer.update(x_physical=x_physical, f_physical=f_physical,
                                      v_numerical=v_numerical, f_damper=f_damper,
                                      applied_damper_rate=applied_damper_rate)
        check_energy(sample.delta_e, self.delta_e_limit)
        rate, carried = (po_pc_rate(sample.delta_e, v_numerical, self.observer.dt, dead_band=self.dead_band,
                                    max_rate=self.max_rate) if self.enabled else (0.0, 0.0))
        self.observer.set_damper_rate(rate)
        return replace(sample, carried_energy=carried), rate
