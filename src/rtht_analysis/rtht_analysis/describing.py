"""Describing-function analysis of the hybrid loop with friction (pure; paper section 5.3).

Paper section 5.3: at low velocity the actuator's friction is comparable to the actuation
force, the actuator's lag at small amplitude grows (Fig. 7) and erodes the stability
margin, so small oscillations at the hybrid resonance grow until they are large enough for
the lag to shrink: a limit cycle. The linear model of :mod:`rtht_analysis.linear` leaves
friction out; this module puts it back by harmonic balance.

**The rig's describing function.** For an oscillation ``c[j] = A sin(w t_j)`` of the command
(superimposed on a drive moving at ``v0``, the test's slow sine seen over a few periods of
the oscillation), the rig core itself (:func:`rtht_rig_sim.config.build_core`: the servo,
its friction law, its internal steps, the command held over each period exactly as the
graph holds it) is run and the first harmonic of the sampled ``x_P[j]`` is taken by least
squares against ``1, t, sin, cos`` (the constant and the ramp are the drive's). The ratio
``R(A, w) = X_P / A`` is the sampled describing function of the transfer system; the
specimen is a spring on the armature at its stiffness along the drive (below). There
is no closed form for a servo with LuGre friction, hence the numerical harmonic balance;
:func:`nonlinearity_df` is the textbook integral for static nonlinearities (the relay),
used to check the method.

**The loop.** With the numerical substructure's exact sampled response
``N(z) = C (zI - Phi)^-1 Gamma`` from the held load-cell force to ``x_N`` (the graph's own
discretisation, :mod:`rtht_common.second_order`), the loop at amplitude ``A`` is
``L(A, w) = k R(A, w) N(e^(jwT))`` and the harmonic balance ``1 + L = 0`` is the limit
cycle. For a frictionless rig ``R`` is the linear rig map and ``L`` equals
:meth:`rtht_analysis.linear.SampledLoop.frequency_response` (a test). At the phase crossover
``w_c`` (``arg L = -180 deg``, near the hybrid resonance) the loop gain ``g(A) = |L|``
decides: ``g > 1`` the oscillation gains energy and grows, ``g < 1`` it loses energy and
decays. The growth rate follows from one Newton step of ``1 + L(z) = 0`` off the unit
circle (``dL/dz = dL/dtheta / (j z)``): ``sigma = rate ln|z_p|`` (1/s).

**Along the drive.** The test's drive (for Fig. 16a a 0.1 Hz sine) is slow against the
oscillation; at each phase of it the specimen's stiffness about ``x_0`` and the drive velocity
``v_0`` set ``sigma(A; x_0, v_0)``, and the oscillation's amplitude over a drive period
changes by the mean ``sigma_bar(A)``. The predicted limit cycle is the amplitude where
``sigma_bar`` falls through zero (stable); none when it is negative at every amplitude;
divergence when it is positive at every amplitude up to the largest analysed.

**The specimen.** An oscillation of amplitude ``A`` about ``x_0`` feels the specimen's own
describing function (:func:`specimen_stiffness`): for the cubic spring
``k1 + 3 k3 x_0^2 + (3/4) k3 A^2``, the tangent stiffness at ``x_0`` plus what the amplitude adds.

**The b = 0 sweep (Fig. 10).** Without a drive (``v_0 = 0``), the stiffness ``k_crit(A)`` where
``g(A) = 1`` is the amplitude-dependent boundary of the loop; the stiffening specimen loses
stability for good above the amplitude where its describing-function stiffness
``k1 + (3/4) k3 A^2`` reaches ``k_crit(A)``. The paper (section 5.1) states the boundary as the
tangent stiffness ``k1 + 3 k3 A^2`` at that amplitude, which is reported beside it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtht_analysis.linear import numerical_zoh
from rtht_common.errors import ConfigError
from rtht_rig_sim import config as rig_config
from rtht_rig_sim.specimen import Specimen
from rtht_transfer import config as transfer_config

#: Interlocks off in the describing-function runs (the rig alone, driven by a known command).
_NO_LIMITS = {'limits.displacement': 1e3, 'limits.velocity': 1e6, 'limits.acceleration': 1e9, 'limits.force': 1e9}


def nonlinearity_df(function: Callable[[np.ndarray], np.ndarray], amplitude: float, *, points: int = 4096) -> complex:
    """Describing function of a static nonlinearity ``y = function(x)`` for ``x = A sin(theta)``.

    ``N(A) = (1 / (pi A)) int_0^2pi y(A sin theta) (sin theta + j cos theta) d theta``: the
    first harmonic of the output over the input's amplitude (Gelb and Vander Velde 1968).
    """
    theta = (np.arange(points) + 0.5) * (2.0 * math.pi / points)
    y = function(amplitude * np.sin(theta))
    in_phase = 2.0 * float(np.mean(y * np.sin(theta)))
    quadrature = 2.0 * float(np.mean(y * np.cos(theta)))
    return complex(in_phase, quadrature) / amplitude


def first_harmonic(times: np.ndarray, samples: np.ndarray, omega: float) -> complex:
    """Coefficient ``p + j q`` of ``p sin(w t) + q cos(w t)`` in ``samples``, with a constant and a
    ramp removed (least squares): the phasor of a sine reference."""
    basis = np.column_stack([np.ones_like(times), times, np.sin(omega * times), np.cos(omega * times)])
    coefficients, *_ = np.linalg.lstsq(basis, samples, rcond=None)
    return complex(coefficients[2], coefficients[3])


def specimen_stiffness(specimen: Specimen, *, offset: float, amplitude: float) -> float:
    """Describing-function stiffness (N/m) of the specimen for ``x = x_0 + A sin(theta)``.

    The first harmonic of ``f_P`` over ``A``: the tangent stiffness for a small ``A``; for the cubic
    spring ``k1 + 3 k3 x_0^2 + (3/4) k3 A^2`` (a test checks it), which is what an oscillation of
    amplitude ``A`` feels, where the tangent at its peak ``k1 + 3 k3 (x_0 + A)^2`` overstates it.
    """
    if amplitude <= 0.0:
        return specimen.tangent_stiffness(offset)
    return nonlinearity_df(lambda x: np.array([specimen.force(offset + v) for v in x]), amplitude, points=256).real


def rig_describing_function(rig: Mapping[str, Any], *, rate: float, amplitude: float, frequency: float,
                            stiffness: float, drive_velocity: float = 0.0, settle: float = 0.3,
                            periods: int = 8, transfer: Mapping[str, Any] | None = None) -> complex:
    """``R(A, w)``: the sampled transfer system's first harmonic of ``x_P[j]`` over the demand's ``A``.

    ``rig``: the rig_sim values (resolved); the specimen is replaced by a linear spring at the
    tangent stiffness ``stiffness`` (N/m). The demand is ``x_N = v0 t_j + A sin(w t_j)`` (m) with
    its exact velocity; ``transfer`` (the transfer node's resolved values; None: the demand is
    the command) turns it into the command and feed-forward force, with the previous reading
    as feedback, as the graph's transfer node does, so a compensator (friction feed-forward,
    inverse model, ...) is part of ``R``. The command is held over each period by the rig core;
    the first ``settle`` seconds (at least two periods of the oscillation) are left out and the
    harmonic is fitted over ``periods`` whole periods that follow.
    """
    values = {**rig, **_NO_LIMITS, 'rate': rate, 'specimen.model': 'linear', 'specimen.stiffness': stiffness,
              'encoder.resolution': 0.0, 'load_cell.noise': 0.0}
    core = rig_config.build_core(values)
    chain = transfer_config.build_core({**transfer, 'rate': rate}) if transfer is not None else None
    omega = 2.0 * math.pi * frequency
    start = max(settle, 2.0 / frequency)
    steps = math.ceil((start + periods / frequency) * rate)
    first = math.ceil(start * rate)
    times = np.arange(1, steps + 1) / rate
    x = np.empty(steps)
    reading: float | None = None
    for j, t in enumerate(times):
        demand = drive_velocity * t + amplitude * math.sin(omega * t)
        if chain is None:
            x[j] = core.step(j, demand).x
        else:
            velocity = drive_velocity + amplitude * omega * math.cos(omega * t)
            command = chain.step(step=j, x_demand=demand, v_demand=velocity, x_feedback=reading)
            x[j] = core.step(j, command.x, command.force_feedforward).x
        reading = float(x[j])
    return first_harmonic(times[first:], x[first:], omega) / amplitude


def numerical_response(*, mass: float, damping: float, stiffness: float, rate: float,
                       frequencies: np.ndarray) -> np.ndarray:
    """``N(e^(jwT))``: from the load-cell force held over each period to ``x_N`` one step later (m/N).

    The numerical substructure's exact ZOH ``z[j+1] = Phi z[j] + Gamma u[j]``, as the node steps it.
    """
    a, gamma = numerical_zoh(mass=mass, damping=damping, stiffness=stiffness, rate=rate)
    z = np.exp(2j * np.pi * np.asarray(frequencies, dtype=float) / rate)
    out = np.empty(z.size, dtype=complex)
    for i, zi in enumerate(z):
        out[i] = np.linalg.solve(zi * np.eye(2) - a, gamma.astype(complex))[0]
    return out


@dataclass(frozen=True)
class Balance:
    """The harmonic balance at one amplitude and operating point.

    ``frequency``: the phase crossover (Hz); ``gain``: ``|L|`` there (> 1 gains energy);
    ``growth``: the oscillation's growth rate (1/s; > 0 grows); ``rig_gain``: ``|R(A, w)|`` there,
    so that ``rig_gain * amplitude`` is the amplitude of ``x_P`` (``amplitude`` is the demand's).
    """

    amplitude: float
    stiffness: float
    drive_velocity: float
    frequency: float
    gain: float
    growth: float
    rig_gain: float = 1.0


@dataclass
class LoopModel:
    """The loop of a configuration for harmonic balance: the numerical substructure and the rig.

    ``band``: the frequencies (Hz) searched for the phase crossover, around the hybrid resonance.
    """

    rig: dict[str, Any]
    transfer: dict[str, Any] | None
    mass: float
    damping: float
    stiffness: float
    rate: float
    band: tuple[float, ...] = field(default_factory=lambda: tuple(np.geomspace(4.0, 18.0, 7)))
    settle: float = 0.3
    periods: int = 8

    def loop(self, *, amplitude: float, stiffness: float, drive_velocity: float,
             frequencies: Sequence[float] | np.ndarray) -> np.ndarray:
        """``L(A, w)`` at ``frequencies`` (Hz) for the specimen's tangent ``stiffness`` (N/m)."""
        grid = np.asarray(frequencies, dtype=float)
        rig = np.array([rig_describing_function(self.rig, rate=self.rate, amplitude=amplitude, frequency=float(f),
                                                stiffness=stiffness, drive_velocity=drive_velocity,
                                                settle=self.settle, periods=self.periods, transfer=self.transfer)
                        for f in grid])
        numerical = numerical_response(mass=self.mass, damping=self.damping, stiffness=self.stiffness,
                                       rate=self.rate, frequencies=grid)
        return stiffness * rig * numerical

    def balance(self, *, amplitude: float, stiffness: float, drive_velocity: float = 0.0) -> Balance:
        """Phase crossover, loop gain and growth rate at ``amplitude`` (m) (see the module docstring).

        The crossover is bracketed on :attr:`band` and refined by two steps of regula falsi on the
        phase (each a rig run at the new frequency). With ``ln(-L)`` written ``ln g + j phi`` and its
        slope ``D`` in ``theta = w T``, the root of ``1 + L = 0`` is ``delta = -ln g / D`` off the
        crossover, so ``ln|z_p| = ln g Im(1/D)``: exact for a loop whose ``ln L`` is linear in
        ``theta``, and of the sign of ``ln g`` whenever the phase falls with frequency.
        """
        def evaluate(frequencies: Sequence[float] | np.ndarray) -> np.ndarray:
            loop = self.loop(amplitude=amplitude, stiffness=stiffness, drive_velocity=drive_velocity,
                             frequencies=frequencies)
            return np.log(-loop)  # ln g + j phi, phi = 0 at the crossover (principal branch about -180 deg)

        band = np.asarray(self.band, dtype=float)
        values = evaluate(band)
        phase = np.unwrap(values.imag)
        phase -= 2.0 * math.pi * round(float(phase[0]) / (2.0 * math.pi))
        values = values.real + 1j * phase
        crossing = np.nonzero((phase[:-1] > 0.0) & (phase[1:] <= 0.0))[0]
        if crossing.size:
            index = int(crossing[0])
        else:  # no crossover in the band: the point nearest to it
            index = min(int(np.argmin(np.abs(phase))), band.size - 2)
        lo, hi = (band[index], values[index]), (band[index + 1], values[index + 1])
        for _ in range(2 if crossing.size else 0):
            weight = lo[1].imag / (lo[1].imag - hi[1].imag)
            f_new = math.exp(math.log(lo[0]) + weight * (math.log(hi[0]) - math.log(lo[0])))
            value = evaluate([f_new])[0]
            value = value.real + 1j * (value.imag - 2.0 * math.pi * round((value.imag - lo[1].imag) / (2 * math.pi)))
            if value.imag > 0.0:
                lo = (f_new, value)
            else:
                hi = (f_new, value)
        weight = lo[1].imag / (lo[1].imag - hi[1].imag) if lo[1].imag != hi[1].imag else 0.5
        weight = float(np.clip(weight, -0.5, 1.5))
        f_cross = math.exp(math.log(lo[0]) + weight * (math.log(hi[0]) - math.log(lo[0])))
        log_gain = float(lo[1].real + weight * (hi[1].real - lo[1].real))
        slope = (hi[1] - lo[1]) / (2.0 * math.pi * (hi[0] - lo[0]) / self.rate)
        growth = self.rate * log_gain * float((1.0 / slope).imag) if slope != 0 else 0.0
        numerical = numerical_response(mass=self.mass, damping=self.damping, stiffness=self.stiffness,
                                       rate=self.rate, frequencies=np.array([f_cross]))[0]
        return Balance(amplitude=amplitude, stiffness=stiffness, drive_velocity=drive_velocity,
                       frequency=f_cross, gain=math.exp(log_gain), growth=growth,
                       rig_gain=math.exp(log_gain) / (stiffness * abs(numerical)))


def loop_model(values: Mapping[str, Mapping[str, Any]]) -> LoopModel:
    """The :class:`LoopModel` of resolved graph values (``numerical``, ``rig_sim`` and, if there, ``transfer``)."""
    numerical, rig = values['numerical'], values['rig_sim']
    mass, stiffness = float(numerical['mass']), float(numerical['stiffness'])
    # The band spans the hybrid resonance of the emulated system at the specimen's stiffness at rest.
    resonance = math.sqrt((stiffness + float(rig['specimen.stiffness'])) / mass) / (2.0 * math.pi)
    band = tuple(float(f) for f in resonance * np.geomspace(0.45, 2.0, 7))
    transfer = dict(values['transfer']) if 'transfer' in values else None
    return LoopModel(rig=dict(rig), transfer=transfer, mass=mass, damping=float(numerical['damping']),
                     stiffness=stiffness, rate=float(numerical['rate']), band=band)


@dataclass(frozen=True)
class Drive:
    """A slow sine drive of the physical substructure: ``x_0(t) = X sin(2 pi f t)``, as the test moves it."""

    amplitude: float
    frequency: float

    def points(self, count: int) -> list[tuple[float, float]]:
        """``(x_0, v_0)`` at ``count`` phases over a quarter period (the rest is symmetric), midpoints."""
        omega = 2.0 * math.pi * self.frequency
        phases = (np.arange(count) + 0.5) * (0.5 * math.pi / count)
        return [(self.amplitude * math.sin(p), self.amplitude * omega * math.cos(p)) for p in phases]


@dataclass
class LimitCycle:
    """The describing-function prediction for a drive: mean growth rate against amplitude.

    ``amplitudes`` are those of the demand's oscillation (the grid analysed), ``physical`` those
    of ``x_P`` it makes (``|R| A``, averaged over the drive; what a run's record shows, about
    1.2 times the demand's at the hybrid resonance through the paper's G(s)). ``amplitude`` and
    ``threshold`` are ``x_P`` amplitudes, interpolated on ``physical``.

    ``verdict``: ``limit cycle`` (a stable one: ``amplitude`` and ``frequency`` given; an
    oscillation grows below it and decays above; where the growth falls through zero more than
    once, the largest such amplitude, which the kicks of the drive's reversals reach),
    ``decays`` (at every amplitude analysed), ``diverges`` (grows at every amplitude up to the
    largest analysed) or ``diverges above`` (decays below ``threshold``, grows above it up to the
    largest analysed). ``threshold``: where the growth rate last turns positive below the limit
    cycle (an unstable limit cycle; with no limit cycle the first rise), None if it does not.
    """

    drive: Drive | None
    amplitudes: np.ndarray
    growth: np.ndarray
    frequency: np.ndarray
    verdict: str
    amplitude: float | None
    cycle_frequency: float | None
    threshold: float | None = None
    physical: np.ndarray | None = None

    def as_dict(self) -> dict[str, Any]:
        return {'drive_amplitude_m': None if self.drive is None else self.drive.amplitude,
                'drive_frequency_hz': None if self.drive is None else self.drive.frequency,
                'amplitude_m': [float(a) for a in self.amplitudes],
                'physical_amplitude_m': None if self.physical is None else [float(a) for a in self.physical],
                'mean_growth_per_s': [float(g) for g in self.growth],
                'crossover_frequency_hz': [float(f) for f in self.frequency],
                'verdict': self.verdict, 'limit_cycle_amplitude_m': self.amplitude,
                'limit_cycle_frequency_hz': self.cycle_frequency, 'threshold_amplitude_m': self.threshold}


def _zero(grid: np.ndarray, values: np.ndarray, i: int) -> float:
    """Where ``values`` crosses zero between ``grid[i]`` and ``grid[i + 1]`` (linear in log amplitude)."""
    weight = values[i] / (values[i] - values[i + 1])
    return float(math.exp(math.log(grid[i]) + weight * (math.log(grid[i + 1]) - math.log(grid[i]))))


def _balance_point(model: LoopModel, amplitude: float, stiffness: float, drive_velocity: float) -> Balance:
    return model.balance(amplitude=amplitude, stiffness=stiffness, drive_velocity=drive_velocity)


def _map(function: Callable[..., Any], model: LoopModel, jobs: Sequence[tuple[float, ...]], workers: int) -> list[Any]:
    """``function(model, *job)`` for each job, over ``workers`` processes (each job a set of
    deterministic rig runs, so where it runs does not change a number)."""
    if workers <= 1 or len(jobs) < 2:
        return [function(model, *job) for job in jobs]
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(function, [model] * len(jobs), *zip(*jobs, strict=True)))


def limit_cycle(model: LoopModel, specimen: Specimen, amplitudes: Sequence[float], *, drive: Drive | None,
                drive_points: int = 4, workers: int = 1) -> LimitCycle:
    """Mean growth rate of an oscillation of each amplitude (m) over the drive, and the verdict.

    Without a drive the oscillation is about rest on the specimen's stiffness there.
    """
    points = drive.points(drive_points) if drive is not None else [(0.0, 0.0)]
    jobs = [(float(a), specimen_stiffness(specimen, offset=x0, amplitude=float(a)), v0)
            for a in amplitudes for x0, v0 in points]
    balances = _map(_balance_point, model, jobs, workers)
    per = len(points)
    growth = [float(np.mean([b.growth for b in balances[i:i + per]])) for i in range(0, len(balances), per)]
    frequency = [float(np.mean([b.frequency for b in balances[i:i + per]])) for i in range(0, len(balances), per)]
    physical = np.array([float(np.mean([b.rig_gain * b.amplitude for b in balances[i:i + per]]))
                         for i in range(0, len(balances), per)])
    rates = np.asarray(growth)
    amplitude = cycle_frequency = threshold = None
    rises = np.nonzero((rates[:-1] <= 0.0) & (rates[1:] > 0.0))[0]
    falls = np.nonzero((rates[:-1] > 0.0) & (rates[1:] <= 0.0))[0]
    if rises.size:  # the rise just below the limit cycle, else the first
        below = rises[rises < falls[-1]] if falls.size else rises[:0]
        threshold = _zero(physical, rates, int(below[-1] if below.size else rises[0]))
    if falls.size:
        i = int(falls[-1])
        amplitude = _zero(physical, rates, i)
        weight = rates[i] / (rates[i] - rates[i + 1])
        cycle_frequency = float(frequency[i] + weight * (frequency[i + 1] - frequency[i]))
        verdict = 'limit cycle'
    elif np.all(rates > 0.0):
        verdict = 'diverges'
    elif rates[-1] > 0.0:
        verdict = 'diverges above'
    else:
        verdict = 'decays'
    return LimitCycle(drive=drive, amplitudes=np.asarray(amplitudes, dtype=float), growth=rates,
                      frequency=np.asarray(frequency), verdict=verdict, amplitude=amplitude,
                      cycle_frequency=cycle_frequency, threshold=threshold, physical=physical)


@dataclass
class SweepBoundary:
    """The amplitude-dependent boundary of the b = 0 sweep: ``k_crit(A)`` and where the specimen meets it.

    ``equivalent``: the specimen's describing-function stiffness at each amplitude about rest (what
    the oscillation feels); ``tangent``: its tangent stiffness at ``|x_P| = A`` (the paper's convention
    in section 5.1). ``loss_amplitude``: the amplitude above which ``equivalent >= k_crit`` at every
    amplitude analysed (None: stable at the largest); ``loss_tangent``: the tangent stiffness there,
    the figure to set beside the paper's 2.4 N/mm. ``unstable_small``: the loop is already unstable
    at the smallest amplitude (friction's lag: the oscillation grows from there to a limit cycle or on).
    """

    amplitudes: np.ndarray
    critical: np.ndarray
    equivalent: np.ndarray
    tangent: np.ndarray
    loss_amplitude: float | None
    loss_tangent: float | None
    unstable_small: bool

    def as_dict(self) -> dict[str, Any]:
        return {'amplitude_m': [float(a) for a in self.amplitudes],
                'critical_stiffness_N_per_m': [None if not math.isfinite(k) else float(k) for k in self.critical],
                'equivalent_stiffness_N_per_m': [float(k) for k in self.equivalent],
                'tangent_stiffness_N_per_m': [float(k) for k in self.tangent],
                'loss_amplitude_m': self.loss_amplitude, 'loss_tangent_stiffness_N_per_m': self.loss_tangent,
                'unstable_at_smallest_amplitude': self.unstable_small}


def critical_stiffness(model: LoopModel, amplitude: float, *, low: float = 1000.0, high: float = 8000.0,
                       tolerance: float = 0.002) -> float:
    """Stiffness (N/m) where the loop gain at ``amplitude`` (no drive) reaches one; inf when below one up to
    ``high``. Regula falsi on ``ln g`` against ``ln k`` (smooth: ``L`` is proportional to ``k`` times a rig
    response that changes slowly with it), bracketed in ``[low, high]``."""
    def log_gain(k: float) -> float:
        return math.log(model.balance(amplitude=amplitude, stiffness=k).gain)

    a, b = math.log(low), math.log(high)
    ga, gb = log_gain(low), log_gain(high)
    if gb < 0.0:
        return math.inf
    if ga >= 0.0:
        return low
    for _ in range(12):
        c = a - ga * (b - a) / (gb - ga)
        gc = log_gain(math.exp(c))
        if abs(gc) < tolerance:
            return math.exp(c)
        if gc < 0.0:
            a, ga = c, gc
            gb *= 0.5 if gb > 0.0 else 1.0  # Illinois: keep the bracket shrinking from both ends
        else:
            b, gb = c, gc
            ga *= 0.5 if ga < 0.0 else 1.0
    return math.exp(c)


def sweep_boundary(model: LoopModel, specimen: Specimen, amplitudes: Sequence[float], *,
                   workers: int = 1) -> SweepBoundary:
    """``k_crit(A)`` over ``amplitudes`` (m) against the specimen's stiffness at each (see :class:`SweepBoundary`)."""
    grid = np.asarray(amplitudes, dtype=float)
    critical = np.array(_map(critical_stiffness, model, [(float(a),) for a in grid], workers))
    equivalent = np.array([specimen_stiffness(specimen, offset=0.0, amplitude=float(a)) for a in grid])
    tangent = np.array([specimen.tangent_stiffness(float(a)) for a in grid])
    margin = equivalent - critical
    loss_amplitude = loss_tangent = None
    if margin[-1] >= 0.0:
        stable = np.nonzero(margin < 0.0)[0]
        if stable.size == 0:
            loss_amplitude = float(grid[0])
        else:
            i = int(stable[-1])
            weight = -margin[i] / (margin[i + 1] - margin[i])
            loss_amplitude = float(grid[i] + weight * (grid[i + 1] - grid[i]))
        loss_tangent = specimen.tangent_stiffness(loss_amplitude)
    return SweepBoundary(amplitudes=grid, critical=critical, equivalent=equivalent, tangent=tangent,
                         loss_amplitude=loss_amplitude, loss_tangent=loss_tangent,
                         unstable_small=bool(margin[0] >= 0.0))


#: The drive of the paper's Fig. 16a: 0.1 Hz, 5 mm on the emulated system (section 5.3).
FIG16A_DRIVE = Drive(amplitude=0.005, frequency=0.1)
#: Oscillation amplitudes analysed by default (m): 20 um to 20 mm.
AMPLITUDES = tuple(float(a) for a in np.geomspace(2e-5, 0.02, 13))
#: Amplitudes of the b = 0 sweep boundary (m): 0.5 to 20 mm (the calibrated rig's loss is near 16 mm).
SWEEP_AMPLITUDES = (0.0005, 0.001, 0.002, 0.004, 0.006, 0.008, 0.010, 0.012, 0.016, 0.020)


def drive_of(values: Mapping[str, Mapping[str, Any]]) -> tuple[Drive | None, str]:
    """The drive a configuration's excitation gives, and where it comes from.

    A sine force moves the emulated system (numerical substructure on the specimen's linear
    stiffness) by ``F / |k + k1 - m w^2 + j c w|``; no excitation: the Fig. 16a drive; any other
    excitation: no drive (the oscillation about rest, as at the start of a sweep).
    """
    numerical, rig = values['numerical'], values['rig_sim']
    kind = numerical['excitation.type']
    if kind == 'none':
        return FIG16A_DRIVE, 'the Fig. 16a drive (0.1 Hz, 5 mm on the emulated system; no excitation in the params)'
    if kind != 'sine':
        return None, f'no drive (excitation {kind}: the oscillation about rest)'
    omega = 2.0 * math.pi * float(numerical['excitation.frequency'])
    dynamic = complex(float(numerical['stiffness']) + float(rig['specimen.stiffness'])
                      - float(numerical['mass']) * omega ** 2, float(numerical['damping']) * omega)
    amplitude = abs(float(numerical['excitation.amplitude'])) / abs(dynamic)
    drive = Drive(amplitude=amplitude, frequency=float(numerical['excitation.frequency']))
    return drive, f'the excitation: {drive.frequency:g} Hz, {1e3 * amplitude:.3g} mm on the emulated system'


@dataclass
class DescribingAnalysis:
    """``rtht margins --describing-function``: the limit cycle along the drive and the sweep's boundary."""

    drive_source: str
    cycle: LimitCycle | None
    boundary: SweepBoundary | None

    def as_dict(self) -> dict[str, Any]:
        return {'drive': self.drive_source, 'limit_cycle': None if self.cycle is None else self.cycle.as_dict(),
                'sweep_boundary': None if self.boundary is None else self.boundary.as_dict()}

    def describe(self) -> str:
        """The tables ``rtht margins --describing-function`` prints."""
        lines = self._cycle_lines() if self.cycle is not None else []
        if self.boundary is not None:
            lines += self._boundary_lines()
        return '\n'.join(lines).strip('\n')

    def _cycle_lines(self) -> list[str]:
        cycle = self.cycle
        assert cycle is not None
        lines = [f'describing-function analysis along {self.drive_source}',
                 f'{"demand (mm)":>11} | {"x_P (mm)":>8} | {"mean growth (1/s)":>17} | {"crossover (Hz)":>14}']
        physical = cycle.physical if cycle.physical is not None else cycle.amplitudes
        for a, p, g, f in zip(cycle.amplitudes, physical, cycle.growth, cycle.frequency, strict=True):
            lines.append(f'{1e3 * a:11.4g} | {1e3 * p:8.4g} | {g:17.3f} | {f:14.2f}')
        if cycle.verdict == 'limit cycle':
            assert cycle.amplitude is not None and cycle.cycle_frequency is not None
            below = ('grows below it' if cycle.threshold is None or cycle.threshold > cycle.amplitude
                     else f'grows from {1e3 * cycle.threshold:.3g} mm up to it')
            lines.append(f'prediction: a limit cycle of {1e3 * cycle.amplitude:.3g} mm of x_P at '
                         f'{cycle.cycle_frequency:.2f} Hz (an oscillation {below} and decays above)')
        elif cycle.verdict == 'diverges above':
            assert cycle.threshold is not None
            lines.append(f'prediction: an oscillation below {1e3 * cycle.threshold:.3g} mm decays, one above it grows '
                         f'(at every amplitude analysed, up to {1e3 * cycle.amplitudes[-1]:g} mm): the threshold is an '
                         'unstable limit cycle')
        elif cycle.verdict == 'diverges':
            lines.append(f'prediction: diverges (grows at every amplitude up to {1e3 * cycle.amplitudes[-1]:g} mm)')
        else:
            lines.append('prediction: no limit cycle (an oscillation of any analysed amplitude decays)')
        return lines

    def _boundary_lines(self) -> list[str]:
        boundary = self.boundary
        assert boundary is not None
        lines = ['', 'b = 0 sweep, oscillation about rest (paper Fig. 10: 2.4 N/mm at 8 mm)',
                  f'{"amplitude (mm)":>14} | {"k_crit (N/mm)":>13} | {"specimen DF (N/mm)":>18} | '
                  f'{"tangent (N/mm)":>14}']
        for a, k, e, t in zip(boundary.amplitudes, boundary.critical, boundary.equivalent, boundary.tangent,
                              strict=True):
            text = 'stable' if not math.isfinite(k) else f'{k / 1e3:13.3f}'
            lines.append(f'{1e3 * a:14.4g} | {text:>13} | {e / 1e3:18.3f} | {t / 1e3:14.3f}')
        if boundary.unstable_small:
            lines.append(f'unstable already at the smallest amplitude analysed, {1e3 * boundary.amplitudes[0]:g} mm')
        if boundary.loss_amplitude is None:
            lines.append('stable at the largest amplitude analysed: the specimen stays below k_crit there')
        else:
            assert boundary.loss_tangent is not None
            lines.append(f'loses stability for good above |x_P| = {1e3 * boundary.loss_amplitude:.2f} mm, where '
                         f'the specimen\'s tangent stiffness is {boundary.loss_tangent / 1e3:.3f} N/mm')
        return lines


def describing_analysis(values: Mapping[str, Mapping[str, Any]], *, amplitudes: Sequence[float] = AMPLITUDES,
                        sweep_amplitudes: Sequence[float] | None = SWEEP_AMPLITUDES,
                        drive_points: int = 4, workers: int | None = None) -> DescribingAnalysis:
    """The describing-function analysis of resolved graph values (b = 0; the transfer node's compensators included).

    Fewer than two ``amplitudes`` leave the limit cycle out, ``sweep_amplitudes`` None the sweep
    boundary; ``workers``: processes for the rig
    runs (default: one per CPU).
    """
    workers = workers if workers is not None else (os.cpu_count() or 1)
    rig = values['rig_sim']
    if values['numerical']['mode'] != 'hybrid':
        raise ConfigError('numerical.mode is displacement: there is no hybrid loop to analyse')
    if values['numerical'].get('model', 'sdof') != 'sdof':
        raise ConfigError('the describing-function analysis is derived for the single-DOF numerical substructure '
                          '(numerical.model sdof); rtht margins without --describing-function takes a model file')
    model = loop_model(values)
    specimen = rig_config.build_specimen(rig)
    drive, source = drive_of(values)
    cycle = (limit_cycle(model, specimen, amplitudes, drive=drive, drive_points=drive_points, workers=workers)
             if len(amplitudes) >= 2 else None)
    boundary = sweep_boundary(model, specimen, sweep_amplitudes, workers=workers) if sweep_amplitudes else None
    return DescribingAnalysis(drive_source=source, cycle=cycle, boundary=boundary)


def plot_describing(analysis: DescribingAnalysis, path: Any) -> None:
    """Mean growth rate against amplitude along the drive, and the sweep's ``k_crit(A)`` beside the
    specimen's describing-function and tangent stiffness (either panel only if analysed)."""
    from rtht_analysis.plotting import pyplot, save

    panels = [p for p in ('cycle', 'boundary') if getattr(analysis, p) is not None]
    figure, axes = pyplot().subplots(1, len(panels), figsize=(6 * len(panels), 4.2), squeeze=False)
    used = list(axes[0])
    if analysis.cycle is not None:
        _plot_cycle(used[0], analysis.cycle)
    if analysis.boundary is not None:
        _plot_boundary(used[-1], analysis.boundary)
    save(figure, used, path, dpi=120)


def _plot_cycle(left: Any, cycle: LimitCycle) -> None:
    left.semilogx(1e3 * cycle.amplitudes, cycle.growth, 'o-')
    left.axhline(0.0, color='k', lw=0.8)
    if cycle.amplitude is not None:
        left.axvline(1e3 * cycle.amplitude, color='C3', ls='--', label=f'limit cycle {1e3 * cycle.amplitude:.3g} mm')
        left.legend(fontsize=8)
    left.set_xlabel('oscillation amplitude (mm)')
    left.set_ylabel('mean growth rate over the drive (1/s)')
    left.set_title('Describing function, b = 0, along the drive', fontsize=10)


def _plot_boundary(right: Any, boundary: SweepBoundary) -> None:
    right.plot(1e3 * boundary.amplitudes, np.where(np.isfinite(boundary.critical), boundary.critical, np.nan) / 1e3,
               'o-', label='k_crit(A): loop gain 1')
    right.plot(1e3 * boundary.amplitudes, boundary.equivalent / 1e3, 'k-', lw=1,
               label='specimen describing-function stiffness')
    right.plot(1e3 * boundary.amplitudes, boundary.tangent / 1e3, 'k:', lw=1, label='specimen tangent stiffness')
    right.axhline(2.4, color='grey', ls='--', lw=0.8, label='paper: 2.4 N/mm at 8 mm')
    right.set_xlabel('oscillation amplitude about rest (mm)')
    right.set_ylabel('stiffness (N/mm)')
    right.set_title('b = 0 sweep: amplitude-dependent boundary', fontsize=10)
    right.legend(fontsize=8)
