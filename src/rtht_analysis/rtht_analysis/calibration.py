"""Calibration of the simulated rig on the paper's actuator characterisation (no rclpy).

Paper section 3.3 (Fig. 7): the actuator with the specimen attached is driven in
displacement by a sweep 0.1 -> 50 Hz over 50 s at 0.5, 1, 1.5 and 2 mm, with and without
Coulomb friction compensation. What the paper measured, and what a calibrated rig must
reproduce:

* the phase lag over 0.1-10 Hz is largest at 0.5 mm and falls with the amplitude;
* friction compensation reduces it at every amplitude, yet at 0.5 mm it stays "markedly
  higher" than at 2 mm (friction is more complex than the compensator's Coulomb law);
* the second-order model identified from the sweep (section 5.3, Fig. 15) is the paper's
  ``G(s) = 72590 / (s^2 + 223.8 s + 61660)`` within 2 dB and 6 degrees over 0.1-50 Hz;
* the frictionless loop's stability boundary is Fig. 10's 2.4 N/mm (the targets file's
  ``boundary``, :mod:`rtht_analysis.calibration_targets`; :mod:`rtht_analysis.rig_fit` fits the
  rig to every target, this module checks recorded sweeps).

:func:`targets` turns those sentences into checks on recorded sweeps; "markedly higher"
is read as: the compensated lag at 0.5 mm at least :data:`MARKED_RATIO` times that at
2 mm. The lag of a sweep is the mean, over the log-spaced bands of
:func:`rtht_analysis.identify.band_response` between 0.1 and 10 Hz, of the phase of
``x_P / x_command`` (degrees, positive behind).

Two pieces of the rig are calibrated separately:

* **The servo** from the identified G(s), exactly: the two-degree-of-freedom servo with
  ``Ki = 0`` has ``x_P / command = (g Kv Kp / M) / (s^2 + (Kv / M) s + (Kv Kp + k_P) / M)``
  on a spring ``k_P``, so :func:`servo_from_model` solves ``Kv = a1 M``,
  ``Kp = (a0 M - k_P) / Kv``, ``g = b0 M / (Kv Kp)``.
* **The friction level** by :func:`fit_friction`: the recorded commands and feed-forward
  forces of the sweeps are replayed through the rig core with candidate levels of the
  rig's friction law, and the positions over the part of each sweep below 10 Hz are
  matched in the mean square (each sweep's error scaled by its own RMS; a time-domain
  error is smooth in the level where band phases jump as stick phases appear).
  :attr:`FrictionFit.residual_deg` reports the fit in the terms of Fig. 7. Replaying is
  exact: the rig's output depends only on its command and feed-forward, which the bag
  holds (the friction compensator's feedback loop is in the recording).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from rtht_analysis.identify import SecondOrderModel, band_response

#: Sweep amplitudes of the paper's Fig. 7 (m).
AMPLITUDES = (0.0005, 0.001, 0.0015, 0.002)
#: Band of the phase-lag figure (Hz): the paper's "0.1-10 Hz" where friction lag shows.
LAG_BAND = (0.1, 10.0)
#: "Markedly higher": compensated lag at 0.5 mm over that at 2 mm, at least.
MARKED_RATIO = 1.5
#: Fig. 15 fit tolerances (the paper's own agreement figures).
MAX_AMPLITUDE_ERROR_DB = 2.0
MAX_PHASE_ERROR_DEG = 6.0
#: The paper's identified G(s) (section 2.3).
PAPER_MODEL = SecondOrderModel(b0=72590.0, a1=223.8, a0=61660.0)


def sweep_config(amplitude: float, *, compensated: bool, duration: float = 50.0) -> dict[str, dict[str, Any]]:
    """Graph overrides of one Fig. 7 sweep (merge over the rig's params): displacement drive, b = 0."""
    return {'numerical': {'mode': 'displacement', 'duration': duration, 'excitation.type': 'sweep',
                          'excitation.amplitude': amplitude, 'excitation.f_start': 0.1, 'excitation.f_end': 50.0,
                          'excitation.sweep_duration': duration},
            'transfer': {'compensator': 'none', 'friction_compensation.enabled': compensated},
            'passivity': {'b': 0.0}}


@dataclass(frozen=True)
class Sweep:
    """One recorded sweep: amplitude (m), compensation, the rig's command, feed-forward and position."""

    amplitude: float
    compensated: bool
    rate: float
    command: np.ndarray
    force_feedforward: np.ndarray
    position: np.ndarray

    def response(self, band: tuple[float, float] = (0.1, 50.0)) -> tuple[np.ndarray, np.ndarray]:
        """Band response ``x_P / x_command`` (centre frequencies in Hz, complex values)."""
        return band_response(self.command, self.position, self.rate, band)

    def lag(self) -> float:
        """Mean phase lag over :data:`LAG_BAND` (degrees, positive behind)."""
        return mean_lag(*self.response(LAG_BAND))


def mean_lag(frequencies: np.ndarray, response: np.ndarray) -> float:
    """Mean of ``-unwrap(angle)`` of a band response (degrees)."""
    return float(np.mean(-np.degrees(np.unwrap(np.angle(response)))))


@dataclass(frozen=True)
class Target:
    """One calibration target: what it asks, the measured value, the requirement, the verdict and the
    room (``slack``: relative, >= 0 when met; how far it misses when < 0)."""

    name: str
    value: str
    requirement: str
    met: bool
    slack: float = math.nan


def lag_table(sweeps: Sequence[Sweep]) -> dict[tuple[bool, float], float]:
    """Mean 0.1-10 Hz lag by (compensated, amplitude)."""
    return {(s.compensated, s.amplitude): s.lag() for s in sweeps}


def model_error(model: SecondOrderModel, reference: SecondOrderModel = PAPER_MODEL,
                band: tuple[float, float] = (0.1, 50.0), points: int = 200) -> tuple[float, float]:
    """Largest amplitude (dB) and phase (degrees) difference of two G(s) over the band."""
    s = 2j * np.pi * np.geomspace(band[0], band[1], points)
    ours = model.b0 / (s ** 2 + model.a1 * s + model.a0)
    theirs = reference.b0 / (s ** 2 + reference.a1 * s + reference.a0)
    return (float(np.max(np.abs(20 * np.log10(np.abs(ours / theirs))))),
            float(np.max(np.abs(np.degrees(np.angle(ours / theirs))))))


def fig7_targets(sweeps: Sequence[Sweep], *, marked_ratio: float = MARKED_RATIO) -> list[Target]:
    """The Fig. 7 targets of the module docstring on recorded sweeps."""
    lags = lag_table(sweeps)
    found: list[Target] = []
    for compensated in (False, True):
        row = [lags[(compensated, a)] for a in AMPLITUDES if (compensated, a) in lags]
        label = 'with' if compensated else 'without'
        steps = [(a - b) / a for a, b in zip(row, row[1:], strict=False)]
        found.append(Target(f'Fig. 7: lag falls with amplitude, {label} compensation',
                            ' > '.join(f'{v:.2f}' for v in row) + ' deg',
                            'strictly decreasing from 0.5 to 2 mm',
                            len(row) == len(AMPLITUDES) and all(step > 0.0 for step in steps),
                            min(steps, default=-1.0)))
    for amplitude in AMPLITUDES:
        if (False, amplitude) in lags and (True, amplitude) in lags:
            raw, comp = lags[(False, amplitude)], lags[(True, amplitude)]
            found.append(Target(f'Fig. 7: compensation reduces the lag at {1e3 * amplitude:g} mm',
                                f'{raw:.2f} -> {comp:.2f} deg', 'lower with compensation', comp < raw,
                                (raw - comp) / raw))
    small, large = lags.get((True, AMPLITUDES[0])), lags.get((True, AMPLITUDES[-1]))
    if small is not None and large is not None:
        found.append(Target('Fig. 7: compensated lag at 0.5 mm markedly higher than at 2 mm',
                            f'{small:.2f} / {large:.2f} = {small / large:.2f}', f'>= {marked_ratio:g}',
                            small >= marked_ratio * large, small / large / marked_ratio - 1.0))
    return found


def model_target(model: SecondOrderModel, reference: SecondOrderModel = PAPER_MODEL, *, amplitude: float,
                 compensated: bool, max_db: float = MAX_AMPLITUDE_ERROR_DB,
                 max_deg: float = MAX_PHASE_ERROR_DEG) -> Target:
    """Fig. 15: the G(s) identified on a sweep against the paper's, over 0.1-50 Hz."""
    db, deg = model_error(model, reference)
    label = 'compensated' if compensated else 'uncompensated'
    return Target(f"Fig. 15: G(s) identified on the {1e3 * amplitude:g} mm {label} sweep against the paper's",
                  f'{db:.2f} dB, {deg:.2f} deg', f'<= {max_db:g} dB and {max_deg:g} deg',
                  db <= max_db and deg <= max_deg, min(1.0 - db / max_db, 1.0 - deg / max_deg))


def boundary_target(boundary: float | None, goal: float, tolerance: float) -> Target:
    """Fig. 10: the frictionless loop's critical stiffness (N/m) against ``goal`` within ``tolerance``."""
    name = 'Fig. 10: critical stiffness of the frictionless loop (rtht margins)'
    requirement = f'{goal / 1e3:.3f} N/mm +- {100 * tolerance:g} %'
    if boundary is None:
        return Target(name, 'stable over the range', requirement, False, -1.0)
    error = boundary / goal - 1.0
    return Target(name, f'{boundary / 1e3:.3f} N/mm ({100 * error:+.1f} %)', requirement,
                  abs(error) <= tolerance, 1.0 - abs(error) / tolerance)


def targets(sweeps: Sequence[Sweep], *, identified: SecondOrderModel, boundary: float | None,
            goal: float = 2400.0, tolerance: float = 0.03, marked_ratio: float = MARKED_RATIO,
            reference: SecondOrderModel = PAPER_MODEL) -> list[Target]:
    """The Fig. 7, Fig. 15 and Fig. 10 targets on recorded sweeps (``rtht calibrate BAGS``).

    ``identified`` is the G(s) fitted to the largest compensated sweep; ``boundary`` the critical
    stiffness (N/m) of the frictionless servo derived from it, in the sampled loop; ``goal`` and
    ``tolerance`` the Fig. 10 target (the targets file's ``boundary``).
    """
    compensated = [s for s in sweeps if s.compensated] or list(sweeps)
    largest = max(compensated, key=lambda s: s.amplitude)
    return [*fig7_targets(sweeps, marked_ratio=marked_ratio),
            model_target(identified, reference, amplitude=largest.amplitude, compensated=largest.compensated),
            boundary_target(boundary, goal, tolerance)]


def servo_from_model(model: SecondOrderModel, *, mass: float, specimen_stiffness: float) -> dict[str, float]:
    """Servo gains whose linear response on the specimen spring is exactly ``model`` (module docstring)."""
    kv = model.a1 * mass
    kp = (model.a0 * mass - specimen_stiffness) / kv
    if not (kv > 0.0 and kp > 0.0):
        raise ValueError(f'{model.describe()} has no servo with positive gains on a {specimen_stiffness:g} N/m '
                         'spring (a0 M must exceed the specimen stiffness)')
    return {'actuator.kv': kv, 'actuator.kp': kp, 'actuator.ki': 0.0,
            'actuator.command_gain': model.b0 * mass / (kv * kp)}


@dataclass(frozen=True)
class FrictionFit:
    """Fitted friction levels, the residual by sweep (phase RMS in degrees) and the evaluations."""

    values: dict[str, float]
    residual_deg: dict[tuple[bool, float], float]
    evaluations: int


def replay(rig_values: Mapping[str, Any], sweep: Sweep, samples: int | None = None) -> np.ndarray:
    """Positions of the rig core for the recorded command and feed-forward of ``sweep``."""
    from rtht_rig_sim import config as rig_config

    rig = rig_config.build_core(rig_values)
    count = sweep.command.size if samples is None else min(samples, sweep.command.size)
    out = np.empty(count)
    for j in range(count):
        out[j] = rig.step(j, float(sweep.command[j]), float(sweep.force_feedforward[j])).x
    return out


def _fit_samples(sweep: Sweep, duration: float) -> int:
    """Samples of the sweep up to just past 10 Hz of a linear 0.1 -> 50 Hz chirp over ``duration``."""
    t_10 = (LAG_BAND[1] * 1.1 - 0.1) / (50.0 - 0.1) * duration
    return min(sweep.command.size, int(math.ceil(t_10 * sweep.rate)))


def fit_friction(sweeps: Sequence[Sweep], rig_values: Mapping[str, Any], *, duration: float,
                 levels: tuple[float, float] = (0.5, 50.0)) -> FrictionFit:
    """The friction level that reproduces the sweeps below 10 Hz (module docstring).

    ``rig_values`` are the resolved ``rig_sim`` parameters of the model to calibrate: its
    servo gains, its friction law and the *shape* of that law (``F_S / F_C``, ``v_S``, the
    bristles) are kept, and the Coulomb level ``F_C`` (with ``F_S`` in proportion) is found
    in ``levels`` (N) by a scan of 16 log-spaced levels and a bounded scalar search around
    the best. ``duration`` is the sweep duration (s), from which the part of each record
    below 10 Hz is found.

    The three levels together (``F_C``, ``F_S``, ``v_S``) are not identifiable this way from
    millimetre sweeps: the least-squares cost has several basins (a higher Coulomb level
    with a smaller Stribeck drop reproduces nearly the same responses), and a local search
    settles in whichever it starts in. The shape is therefore a modelling choice (the
    Fig. 7 targets constrain it; the report's sensitivity table shows what it changes),
    and the level, which the compensator must know, is measured.
    """
    base = dict(rig_values)
    coulomb0 = float(base['friction.coulomb'])
    if not coulomb0 > 0.0:
        raise ValueError('the friction fit scales the rig\'s friction law: give it friction.coulomb > 0')
    ratio = float(base['friction.static']) / coulomb0
    records = []
    for sweep in sweeps:
        samples = _fit_samples(sweep, duration)
        records.append((sweep, Sweep(sweep.amplitude, sweep.compensated, sweep.rate, sweep.command[:samples],
                                     sweep.force_feedforward[:samples], sweep.position[:samples])))
    evaluations = 0

    def values_of(log_level: float) -> dict[str, float]:
        coulomb = math.exp(log_level)
        return {'friction.coulomb': coulomb, 'friction.static': ratio * coulomb}

    def cost(log_level: float) -> float:
        nonlocal evaluations
        evaluations += 1
        candidate = {**base, **values_of(log_level)}
        return float(sum(np.mean(((replay(candidate, clipped) - clipped.position) / np.std(clipped.position)) ** 2)
                         for _, clipped in records))

    grid = np.linspace(math.log(levels[0]), math.log(levels[1]), 16)
    costs = [cost(float(g)) for g in grid]
    best = int(np.argmin(costs))
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    result = optimize.minimize_scalar(cost, bounds=(float(low), float(high)), method='bounded',
                                      options={'xatol': 1e-4})
    fitted = values_of(float(result.x))
    candidate = {**base, **fitted}
    per_sweep = {}
    for sweep, clipped in records:
        simulated = band_response(clipped.command, replay(candidate, clipped), clipped.rate, LAG_BAND)[1]
        measured = clipped.response(LAG_BAND)[1]
        per_sweep[(sweep.compensated, sweep.amplitude)] = float(
            np.sqrt(np.mean(np.degrees(np.angle(simulated / measured)) ** 2)))
    return FrictionFit(values=fitted, residual_deg=per_sweep, evaluations=evaluations)


def describe_targets(found: Sequence[Target]) -> str:
    """The targets as a text table."""
    width = max(len(t.name) for t in found)
    lines = [f'{"target":<{width}} | measured | required | met']
    lines += [f'{t.name:<{width}} | {t.value} | {t.requirement} | {"yes" if t.met else "NO"}' for t in found]
    return '\n'.join(lines)
