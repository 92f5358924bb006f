"""The RTHS benchmark's evaluation criteria J1-J9 and its published table (pure, no rclpy).

Silva, Gomez, Maghareh, Dyke, Spencer, "Benchmark control problem for real-time hybrid
simulation", Mechanical Systems and Signal Processing 135 (2020) 106381; preprint V23 and its
companion code "RTHS code RT V23" (repository MECHS-RCN/BENCHMARKS).

The criteria follow the companion code's ``F4_evaluation.m``, not the preprint's Eqs. (12)-(20):
the code orders J4-J9 differently (J4, J5: first floor RMS and peak; J6, J7: RMS of the second
and third floors; J8, J9: their peaks; the preprint has J4 RMS, J5-J6 RMS, J7 peak, J8-J9 peaks)
and normalises by the standard deviation where the preprint writes the root of the sum of
squares. The preprint's Table 3 was made by the code, and its columns read in the code's order
(the RMS criteria J4, J6, J7 are alike, as are the peaks J5, J8, J9), so we follow the code:

* J1: the tracking delay (ms): the lag ``k`` in 0..49 samples that maximises the Pearson
  correlation of ``x_m[i + k]`` with ``y_n1[i]``, times the sample period;
* J2, J3: tracking error ``x_m - y_n1``: standard deviation over that of ``y_n1``, and peak over
  peak (%);
* J4, J5: the first floor as measured against the reference structure ``x_m - x_r1``: standard
  deviation and peak, normalised likewise (%);
* J6, J7: the numerical second and third floors against the reference, standard deviation (%);
* J8, J9: the same, peak (%).

``x_m`` is the measured actuator displacement, ``y_n`` the numerical substructure's floor
displacements and ``x_r`` the reference (monolithic) structure's, all sampled at the same
instants ``t_j``. The code rounds J1 to 0.1 ms and the rest to 0.01 %; so do we.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rtht_common.errors import ConfigError

NAMES = ('J1', 'J2', 'J3', 'J4', 'J5', 'J6', 'J7', 'J8', 'J9')
UNITS = {'J1': 'ms', **{name: '%' for name in NAMES[1:]}}
MEANINGS = {
    'J1': 'tracking delay (cross-correlation)', 'J2': 'tracking error, normalised RMS',
    'J3': 'tracking error, normalised peak', 'J4': '1st floor (measured) vs reference, normalised RMS',
    'J5': '1st floor (measured) vs reference, normalised peak', 'J6': '2nd floor vs reference, normalised RMS',
    'J7': '3rd floor vs reference, normalised RMS', 'J8': '2nd floor vs reference, normalised peak',
    'J9': '3rd floor vs reference, normalised peak',
}
#: Preprint V23, Table 3: the sample controller (PI with phase lead), El Centro at 40 %, nominal plant.
PUBLISHED: dict[int, tuple[float, ...]] = {
    1: (4.6, 10.4, 11.5, 36.1, 19.0, 32.3, 32.4, 14.8, 14.8),
    2: (4.6, 9.8, 11.1, 33.1, 17.1, 30.5, 30.5, 15.3, 15.2),
    3: (4.6, 9.1, 10.2, 49.9, 36.7, 49.8, 49.8, 35.5, 35.6),
    4: (4.6, 10.5, 11.3, 72.6, 35.2, 68.5, 68.7, 33.4, 33.3),
}
#: Table 1: floor mass (kg) and modal damping ratio of the reference structure of each case.
CASES: dict[int, tuple[float, float]] = {1: (1000.0, 0.05), 2: (1100.0, 0.04), 3: (1300.0, 0.03), 4: (1000.0, 0.03)}
MAX_LAG = 50  # samples searched for J1 (F4_evaluation.m: N = 1:50)


def published(case: int) -> dict[str, float]:
    """The preprint's Table 3 row of ``case`` (1-4)."""
    if case not in PUBLISHED:
        raise ConfigError(f'the benchmark has cases 1-4; got {case!r}')
    return dict(zip(NAMES, PUBLISHED[case], strict=True))


def _normalised(error: np.ndarray, reference: np.ndarray, *, peak: bool) -> float:
    if peak:
        scale = float(np.max(np.abs(reference)))
        return 100.0 * float(np.max(np.abs(error))) / scale if scale > 0.0 else float('nan')
    scale = float(np.std(reference, ddof=1))
    return 100.0 * float(np.std(error, ddof=1)) / scale if scale > 0.0 else float('nan')


def tracking_delay_samples(measured: np.ndarray, target: np.ndarray, max_lag: int = MAX_LAG) -> int:
    """The lag ``k`` (samples, ``0 <= k < max_lag``) of the largest Pearson correlation of
    ``measured[k:]`` with ``target[:N - k]`` (F4_evaluation.m's ``corr`` loop; the first on ties)."""
    count = min(measured.size, target.size)
    best, best_lag = -np.inf, 0
    for lag in range(min(max_lag, count - 2)):
        a, b = measured[lag:count], target[:count - lag]
        if np.std(a) == 0.0 or np.std(b) == 0.0:
            continue
        value = float(np.corrcoef(a, b)[0, 1])
        if value > best:
            best, best_lag = value, lag
    return best_lag


def criteria(*, measured: np.ndarray, numerical: np.ndarray, reference: np.ndarray, rate: float,
             rounded: bool = True) -> dict[str, float]:
    """J1-J9 (module docstring) of one run.

    ``measured``: ``x_m`` (m, by sample); ``numerical``: the numerical floors ``y_n`` (samples x 3,
    m; column 0 is the interface floor, the actuator's target); ``reference``: the reference
    structure's floors (samples x 3, m); all at the instants ``j / rate``. ``rounded``: as the
    benchmark's code rounds (J1 to 0.1 ms, the others to 0.01 %).
    """
    x_m = np.asarray(measured, dtype=float).reshape(-1)
    y_n = np.asarray(numerical, dtype=float)
    x_r = np.asarray(reference, dtype=float)
    if y_n.ndim != 2 or x_r.ndim != 2 or y_n.shape[1] < 3 or x_r.shape[1] < 3:
        raise ConfigError('the benchmark criteria need three floors of numerical and reference displacements')
    count = min(x_m.size, y_n.shape[0], x_r.shape[0])
    if count < MAX_LAG + 2:
        raise ConfigError(f'the benchmark criteria need more than {MAX_LAG + 2} samples; got {count}')
    x_m, y_n, x_r = x_m[:count], y_n[:count], x_r[:count]
    values = {
        'J1': 1e3 * tracking_delay_samples(x_m, y_n[:, 0]) / rate,
        'J2': _normalised(x_m - y_n[:, 0], y_n[:, 0], peak=False),
        'J3': _normalised(x_m - y_n[:, 0], y_n[:, 0], peak=True),
        'J4': _normalised(x_m - x_r[:, 0], x_r[:, 0], peak=False),
        'J5': _normalised(x_m - x_r[:, 0], x_r[:, 0], peak=True),
        'J6': _normalised(y_n[:, 1] - x_r[:, 1], x_r[:, 1], peak=False),
        'J7': _normalised(y_n[:, 2] - x_r[:, 2], x_r[:, 2], peak=False),
        'J8': _normalised(y_n[:, 1] - x_r[:, 1], x_r[:, 1], peak=True),
        'J9': _normalised(y_n[:, 2] - x_r[:, 2], x_r[:, 2], peak=True),
    }
    if rounded:
        values = {name: round(value, 1 if name == 'J1' else 2) for name, value in values.items()}
    return values


def measured_at_demand_instants(x_physical: np.ndarray) -> np.ndarray:
    """``x_m(t_j)`` from the bag's ``physical_feedback``: feedback ``j`` is read at ``t_{j+1}``
    (the command of step ``j`` is held over the period after ``t_j``), so ``x_m(t_j)`` is feedback
    ``j - 1``, and the actuator is at rest at ``t_0``."""
    x = np.asarray(x_physical, dtype=float).reshape(-1)
    return np.concatenate([[0.0], x[:-1]]) if x.size else x


def bag_criteria(bag: Any, values: Mapping[str, Mapping[str, Any]], *, reference: np.ndarray | None = None
                 ) -> dict[str, float]:
    """J1-J9 of a recorded benchmark test (a three-floor model file): ``x_m`` from
    ``physical_feedback`` (:func:`measured_at_demand_instants`), ``y_n`` from every DOF of
    ``numerical_state``, and the reference from :func:`rtht_analysis.emulated.emulated_structure`
    of the run's own parameters (the whole structure: the file's ``M``, ``C`` and ``K_N`` plus the
    specimen's stiffness), unless ``reference`` is given."""
    from rtht_analysis.emulated import emulated_structure

    if not bag.dofs or bag.dofs['x'].shape[1] < 3:
        raise ConfigError('the benchmark criteria need a three-floor numerical substructure (its bag has '
                          f'{bag.dofs["x"].shape[1] if bag.dofs else 1} DOF)')
    rate = float(values['numerical']['rate'])
    y_n = bag.dofs['x']
    x_m = measured_at_demand_instants(bag.traces['physical_feedback']['x'])
    count = min(y_n.shape[0], x_m.size)
    truth = emulated_structure(values, count) if reference is None else reference
    return criteria(measured=x_m[:count], numerical=y_n[:count], reference=truth[:count], rate=rate)


def summary_table(rows: Mapping[str, Mapping[str, float]], *, title: str = '') -> str:
    """A text table: one row per entry of ``rows`` (label -> J1..J9)."""
    lines = [title] if title else []
    lines.append(f"{'':<24}" + ''.join(f' {name:>8}' for name in NAMES))
    lines.append(f"{'':<24}" + ''.join(f" {'(' + UNITS[name] + ')':>8}" for name in NAMES))
    for label, row in rows.items():
        lines.append(f'{label:<24}' + ''.join(
            f" {row[name]:>8.{1 if name == 'J1' else 2}f}" if name in row else f" {'-':>8}" for name in NAMES))
    return '\n'.join(lines)
