"""The passivity controllers compared on the paper's experiments: figures of one run, and the text (no rclpy).

Each figure is measured against the emulated system (paper section 3.2, a perfect transfer
system; :mod:`rtht_analysis.emulated`) of the same run's parameters:

* sweep (Fig. 11): the outcome, the FRF error near resonance -- the mean of
  ``|H_hybrid - H_emulated| / |H_emulated|`` over the sweep's bands within +-30 % of the
  emulated resonance (``H = x_P / f`` band by band, :func:`rtht_analysis.metrics.sweep_response`)
  -- and the largest ``delta_e``;
* step (Fig. 13): the 2 % settling time against the emulated system's;
* impulse (Fig. 14): the normalised RMS error of ``x_P`` against the emulated response;
* sine (Fig. 16a): the limit-cycle amplitude over the second half
  (:func:`rtht_analysis.metrics.limit_cycle_amplitude`), against the emulated system's own;
* the RTHS benchmark: its J2-J9 (:mod:`rtht_analysis.benchmark`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtht_analysis import metrics

#: Half-width of the band around the emulated resonance in which the FRF error is taken.
RESONANCE_BAND = 0.3


@dataclass
class Row:
    """One controller on one experiment: the outcome and its figures (SI units, fractions)."""

    experiment: str
    controller: str
    outcome: str
    reason: str = ''
    figures: dict[str, float] = field(default_factory=dict)


def resonance_error(frequency: np.ndarray, hybrid: np.ndarray, emulated: np.ndarray) -> float:
    """Mean relative FRF error over the bands within +-:data:`RESONANCE_BAND` of the emulated peak."""
    peak = float(frequency[int(np.argmax(np.abs(emulated)))])
    near = np.abs(frequency / peak - 1.0) <= RESONANCE_BAND
    return float(np.mean(np.abs(hybrid[near] - emulated[near]) / np.abs(emulated[near])))


def run_figures(kind: str, numerical: Mapping[str, Any], traces: Mapping[str, Mapping[str, np.ndarray]],
                emulated: np.ndarray, rate: float) -> dict[str, float]:
    """The figures of the module docstring for one run of excitation ``kind`` (its recorded traces)."""
    x_p = np.asarray(traces['physical_feedback']['x'])
    delta_e = np.asarray(traces['energy']['delta_e'])
    steps = min(x_p.size, emulated.size)
    figures: dict[str, float] = {'max_delta_e': float(np.max(delta_e)) if delta_e.size else 0.0,
                                 'carried_energy': float(np.sum(traces['energy']['carried_energy']))}
    if steps < 10:
        return figures
    x_p, truth = x_p[:steps], emulated[:steps]
    if kind == 'sweep':
        force = np.asarray(traces['numerical_state']['excitation'])[:steps]
        f_start, f_end = float(numerical['excitation.f_start']), float(numerical['excitation.f_end'])
        duration = float(numerical['excitation.sweep_duration'])
        band = (max(f_start, 0.1), f_end)
        frequency, hybrid = metrics.sweep_response(force, x_p, rate, f_start=f_start, f_end=f_end, duration=duration,
                                                   band=band)
        _, ideal = metrics.sweep_response(force, truth, rate, f_start=f_start, f_end=f_end, duration=duration,
                                          band=band)
        count = min(hybrid.size, ideal.size)
        if count:
            figures['frf_error'] = resonance_error(frequency[:count], hybrid[:count], ideal[:count])
    elif kind == 'step':
        figures['settling'] = metrics.step_metrics(x_p, rate).settling_time
        figures['emulated_settling'] = metrics.step_metrics(truth, rate).settling_time
        figures['overshoot'] = metrics.step_metrics(x_p, rate).overshoot
    elif kind == 'impulse':
        figures['nrms'] = metrics.normalised_rms_error(truth, x_p)
    elif kind == 'sine':
        frequency_hz = float(numerical['excitation.frequency'])
        window = slice(steps // 2, steps)
        figures['limit_cycle'] = metrics.limit_cycle_amplitude(x_p[window], frequency_hz, rate)
        figures['emulated_limit_cycle'] = metrics.limit_cycle_amplitude(truth[window], frequency_hz, rate)
    return figures


# -- the text --------------------------------------------------------------------------------------------

#: experiment -> (figure key, its column heading, how to print it, lower is better)
COLUMNS: dict[str, list[tuple[str, str, str]]] = {
    'sweep': [('frf_error', 'FRF error near resonance', 'percent'), ('max_delta_e', 'max delta_e (J)', 'g4')],
    'step': [('settling', '2 % settling (s)', 'f3'), ('overshoot', 'overshoot', 'percent'),
             ('max_delta_e', 'max delta_e (J)', 'g4')],
    'impulse': [('nrms', 'NRMS error vs emulated', 'percent'), ('max_delta_e', 'max delta_e (J)', 'g4')],
    'sine': [('limit_cycle', 'limit-cycle amplitude (mm)', 'mm'), ('max_delta_e', 'max delta_e (J)', 'g4')],
    'benchmark': [(f'J{n}', f'J{n} (%)', 'f2') for n in range(2, 10)],
}


def _format(value: float | None, how: str) -> str:
    if value is None or not math.isfinite(value):
        return '-'
    if how == 'percent':
        return f'{100 * value:.1f} %'
    if how == 'mm':
        return f'{1e3 * value:.3f}'
    if how == 'f3':
        return f'{value:.3f}'
    if how == 'f2':
        return f'{value:.2f}'
    return f'{value:.4g}'


def table(rows: Sequence[Row], kind: str) -> list[str]:
    """A markdown table of ``rows`` (one experiment), outcome then the figures of ``kind``."""
    columns = COLUMNS[kind]
    lines = ['| controller | outcome | ' + ' | '.join(head for _, head, _ in columns) + ' |',
             '|---|---|' + '---|' * len(columns)]
    for row in rows:
        cells = [_format(row.figures.get(key) if row.outcome == 'finished' else None, how)
                 for key, _, how in columns]
        outcome = row.outcome if row.outcome == 'finished' else f'aborted ({row.reason.split(":")[0]})'
        lines.append(f'| {row.controller} | {outcome} | ' + ' | '.join(cells) + ' |')
    return lines


def best(rows: Sequence[Row], key: str, *, target: float | None = None) -> Row | None:
    """The finished row with the lowest ``key`` (closest to ``target`` if given)."""
    finished = [r for r in rows if r.outcome == 'finished' and math.isfinite(r.figures.get(key, math.nan))]
    if not finished:
        return None
    if target is None:
        return min(finished, key=lambda r: r.figures[key])
    return min(finished, key=lambda r: abs(r.figures[key] - target))


def verdict(rows: Sequence[Row], kind: str) -> str:
    """Which controller wins on the experiment's first figure, and which keep ``delta_e`` lowest."""
    aborted = [r.controller for r in rows if r.outcome != 'finished']
    parts = []
    if aborted:
        parts.append(f'{", ".join(aborted)} {"does" if len(aborted) == 1 else "do"} not finish')
    key, heading, how = COLUMNS[kind][0]
    target = None
    if kind == 'step':
        target = next((r.figures.get('emulated_settling') for r in rows if 'emulated_settling' in r.figures), None)
    winner = best(rows, key, target=target)
    if winner is not None:
        ranked = sorted((r for r in rows if r.outcome == 'finished' and key in r.figures),
                        key=lambda r: abs(r.figures[key] - target) if target is not None else r.figures[key])
        runner = ranked[1] if len(ranked) > 1 else None
        closest = ' closest to the emulated system\'s' if target is not None else ' lowest'
        parts.append(f'{heading}{closest}: {winner.controller} ({_format(winner.figures[key], how)}'
                     + (f', then {runner.controller} {_format(runner.figures[key], how)}' if runner else '') + ')')
    if kind != 'benchmark':
        energetic = best(rows, 'max_delta_e')
        if energetic is not None:
            parts.append(f'least energy added: {energetic.controller} '
                         f'({_format(energetic.figures["max_delta_e"], "g4")} J)')
    return '; '.join(parts) + '.'
