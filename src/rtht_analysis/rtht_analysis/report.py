"""The report's figures and text, from the results of its experiments (no rclpy).

:mod:`rtht_bringup.report` runs the experiments through the node graph and analyses
each bag; this module draws the paper's figures from them and writes the comparison
table and the discussion, every sentence computed from the measured figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rtht_analysis.margins import PAPER_CRITICAL_STIFFNESS
from rtht_analysis.plotting import bode, pyplot, save

#: Gain b of the experiments behind a pure delay (paper section 4; the paper does not state it).
PASSIVITY_GAIN_DELAY = 100.0


@dataclass
class Experiment:
    """One run of the report: name, paper figure, configuration, full and quick durations."""

    name: str
    figure: str
    config: dict[str, dict[str, Any]]
    duration: float
    quick: float
    result: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    energy: dict[str, np.ndarray] = field(default_factory=dict)
    wall: float = 0.0


def by_name(runs: list[Experiment]) -> dict[str, Experiment]:
    return {run.name: run for run in runs}


def plot_time(runs: list[Experiment], path: Path, title: str, *, emulated: bool = True,
               window: tuple[float, float] | None = None) -> None:
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(10, 4))
    if emulated and runs:
        signals = runs[0].signals
        axis.plot(signals['t'], 1e3 * signals['emulated'], 'k--', lw=1.0, label='emulated')
    for run in runs:
        label = run.name.split('_', 1)[1] + ('' if run.result['outcome'] == 'finished' else ' (aborted)')
        axis.plot(run.signals['t'], 1e3 * run.signals['x_P'], lw=0.7, label=label)
    if window is not None:
        axis.set_xlim(*window)
    axis.set_xlabel('time (s)')
    axis.set_ylabel('x_P (mm)')
    axis.set_title(title)
    axis.legend(fontsize=7)
    save(figure, [axis], path)


def plot_frf(runs: list[Experiment], path: Path, title: str) -> None:
    plt = pyplot()
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    drawn_emulated = False
    for run in runs:
        signals = run.signals
        if 'frequency' not in signals:
            continue
        if not drawn_emulated:
            bode(top, bottom, signals['frequency'], signals['H_emulated'], 'k--', label='emulated')
            drawn_emulated = True
        if run.result['outcome'] != 'finished':
            continue
        bode(top, bottom, signals['frequency'], signals['H_hybrid'], label=run.name.split('_', 1)[1])
    top.set_ylabel('x_P / f (dB re 1 m/N)')
    bottom.set_ylabel('phase (deg)')
    bottom.set_xlabel('frequency (Hz)')
    top.set_title(title)
    top.legend(fontsize=7)
    save(figure, [top, bottom], path)


def plot_energy(runs: list[Experiment], path: Path) -> None:
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(9, 4))
    for run in runs:
        axis.plot(run.energy['t'], run.energy['delta_e'], label=run.name.split('_', 1)[1])
    axis.axhline(0.0, color='k', ls='--', lw=0.8, label='emulated (0 J)')
    axis.set_xlabel('time (s)')
    axis.set_ylabel('net actuator energy delta_e (J)')
    axis.set_title('Net energy added by the actuator (paper Fig. 12)')
    axis.legend(fontsize=8)
    save(figure, [axis], path)


def _reduction(uncompensated: float, compensated: float) -> float:
    return 100.0 * (1.0 - compensated / uncompensated) if uncompensated > 0 else math.nan


def _boundary(table: Any) -> str:
    """``3.05 N/mm (14.8 mm)``: the critical stiffness and, on the cubic specimen, its amplitude."""
    if table.critical is None:
        return 'stable over the range'
    text = f'{table.critical / 1e3:.2f} N/mm'
    if table.critical_displacement is not None and table.critical > table.k1:
        text += f' ({1e3 * table.critical_displacement:.1f} mm)'
    return text


def _relative(ours: float | None, paper: float) -> str:
    return 'n/a' if ours is None else f'{100.0 * (ours / paper - 1.0):+.0f} %'


def _agreement_points(ours: float, paper: float) -> str:
    """Agreement of two percentages: within 10 points agrees, else the signed difference."""
    if not math.isfinite(ours):
        return 'n/a'
    return 'agrees' if abs(ours - paper) <= 10.0 else f'differs by {ours - paper:+.0f} points'


def _fmt(value: float, digits: int = 3) -> str:
    return 'n/a' if value is None or (isinstance(value, float) and not math.isfinite(value)) else f'{value:.{digits}g}'


def comparison_rows(named: dict[str, Experiment], tables: list[Any]) -> list[tuple[str, str, str, str, str]]:
    rows: list[tuple[str, str, str, str, str]] = []

    def outcome(name: str) -> str:
        return named[name].result['outcome']

    rows.append(('Fig. 8', '20 kN/m, 3 ms delay, b = 0', 'unstable', outcome('fig8_linear_20kN_b0'),
                 'agrees' if outcome('fig8_linear_20kN_b0') == 'aborted' else 'differs'))
    rows.append(('Fig. 8', f'20 kN/m, 3 ms delay, b = {PASSIVITY_GAIN_DELAY:g}', 'stable',
                 outcome('fig8_linear_20kN_b100'),
                 'agrees' if outcome('fig8_linear_20kN_b100') == 'finished' else 'differs'))
    step_b0 = named['fig9_step_cubic_b0'].result
    step_b = named['fig9_step_cubic_b100'].result
    rows.append(('Fig. 9b', 'cubic step, 3 ms delay: 2 % settling, b = 0 / b = 100 / emulated', 'restored envelope',
                 f"{_fmt(step_b0.get('step', {}).get('settling_time_s'))} s / "
                 f"{_fmt(step_b.get('step', {}).get('settling_time_s'))} s / "
                 f"{_fmt(step_b.get('step', {}).get('emulated_settling_time_s'))} s",
                 'qualitative (paper gives no number)'))
    servo, tf2 = tables[0], tables[1]
    rows.append(('Fig. 10', 'stiffness where the sampled loop (b = 0) loses stability, servo model',
                 '2.4 N/mm (8 mm)', _boundary(servo), _relative(servo.critical, PAPER_CRITICAL_STIFFNESS)))
    rows.append(('Fig. 10', "same with the paper's G(s) as the actuator (tf2)", '2.4 N/mm', _boundary(tf2),
                 _relative(tf2.critical, PAPER_CRITICAL_STIFFNESS)))
    for gain in (0.0, 1.0, 25.0):
        result = named[f'fig11_sweep_cubic_b{gain:g}'].result
        paper = 'unstable' if gain == 0 else 'stable'
        sweep = result.get('sweep', {})
        ours = result['outcome'] + (f", peak {sweep['peak_db']:.1f} dB at {sweep['peak_hz']:.1f} Hz"
                                    if sweep and result['outcome'] == 'finished' else '')
        agree = (result['outcome'] == 'aborted') == (gain == 0)
        rows.append(('Fig. 11', f'cubic 15 N sweep, b = {gain:g}', paper, ours, 'agrees' if agree else 'differs'))
    energies = [named[f'fig11_sweep_cubic_b{g:g}'].result['energy'].get('peak_delta_e_J', math.nan)
                for g in (1.0, 25.0)]
    rows.append(('Fig. 12', 'peak net actuator energy, b = 1 / b = 25', 'falls with b',
                 f'{_fmt(energies[0])} J / {_fmt(energies[1])} J',
                 'agrees' if energies[1] < energies[0] else 'differs'))
    step = named['fig13_step10mm_b25'].result.get('step', {})
    settling, emulated = step.get('settling_time_s', math.nan), step.get('emulated_settling_time_s', math.nan)
    rows.append(('Fig. 13', '2 % settling time with passivity (b = 25) vs emulated', '0.674 s vs 0.684 s',
                 f'{_fmt(settling)} s vs {_fmt(emulated)} s',
                 f'ratio {_fmt(settling / emulated)} (paper {0.674 / 0.684:.3g})'))
    error_mm = 1e3 * step.get('steady_state_error_m', math.nan)
    rows.append(('Fig. 13', 'steady-state error', '0.2 mm', f'{error_mm:.3f} mm',
                 'ours is the exact specimen model; the paper attributes its error to the fit'))
    base = named['fig16_0.1Hz_uncompensated'].result.get('sine', {}).get('limit_cycle_amplitude_m', math.nan)
    for case, paper in (('friction', 24.5), ('friction+lag', 64.0), ('passivity', 95.0)):
        value = named[f'fig16_0.1Hz_{case}'].result.get('sine', {}).get('limit_cycle_amplitude_m', math.nan)
        reduction = _reduction(base, value)
        rows.append(('Fig. 16a', f'limit-cycle reduction at 0.1 Hz, {case}', f'{paper:g} %',
                     f'{_fmt(reduction)} % (uncompensated {1e3 * base:.3f} mm)',
                     _agreement_points(reduction, paper)))
    lags = {case: named[f'fig17_20Hz_{case}'].result.get('sine', {}).get('phase_lag_vs_emulated_deg', math.nan)
            for case in ('passivity', 'passivity+lag')}
    rows.append(('Fig. 17c', 'phase lag at 20 Hz vs emulated, passivity', '35.3 deg', f"{_fmt(lags['passivity'])} deg",
                 f"{lags['passivity'] - 35.3:+.1f} deg"))
    reduced = lags['passivity+lag'] < lags['passivity']
    rows.append(('Fig. 17c', 'phase lag at 20 Hz vs emulated, passivity+lag', '13.7 deg',
                 f"{_fmt(lags['passivity+lag'])} deg",
                 (f"lag compensation removes {_fmt(100 * (1 - lags['passivity+lag'] / lags['passivity']))} % of it "
                  f"(paper {100 * (1 - 13.7 / 35.3):.0f} %)") if reduced else 'lag compensation does not reduce it'))
    return rows


def discussion(named: dict[str, Experiment], rows: list[tuple[str, str, str, str, str]], tables: list[Any],
                quick: bool) -> list[str]:
    """Discussion bullets written from the measured outcomes (never from expectations)."""
    bullets = []
    if quick:
        bullets.append('- This is a `--quick` report: every run was cut to 1-2 s, so sweeps do not reach the '
                       'resonance, steps do not settle and 0.1 Hz sines do not complete a cycle. Only the pipeline '
                       'is exercised; run `rtht report` for the comparison.')
    stability = [row for row in rows if row[0] in ('Fig. 8', 'Fig. 11')]
    agreeing = [row for row in stability if row[4] == 'agrees']
    if len(agreeing) == len(stability):
        bullets.append('- Stability (Fig. 8, 11) is reproduced: the stiff 20 kN/m specimen behind a 3 ms delay and '
                       'the stiffening cubic specimen under the 15 N sweep are unstable without passivity control '
                       '(the rig interlock aborts them) and stable with it.')
    else:
        bullets.append('- Stability (Fig. 8, 11): ' + '; '.join(f'{row[1]}: paper {row[2]}, ours {row[3]}'
                                                                for row in stability if row[4] != 'agrees')
                       + ' -- the rows that differ.')
    servo, tf2 = tables[0].critical, tables[1].critical
    unit_gain = tables[3].critical if len(tables) > 3 else None
    if servo and tf2:
        bullets.append(
            f"- Fig. 10: the boundaries are those of the sampled loop the graph runs (exact discrete model, "
            f"checked against time-domain runs of the reference loop). The paper's G(s) as the actuator loses "
            f"stability at {tf2 / 1e3:.2f} N/mm ({_relative(tf2, PAPER_CRITICAL_STIFFNESS)} from the paper's "
            f"2.4 N/mm), the boundary of the continuous loop N(s), G(s), k_P as well: holding command j over "
            f"(t_(j-1), t_j] cancels the half-sample lag of holding f_P."
            + (f" The same G(s) scaled to unit static gain gives {unit_gain / 1e3:.2f} N/mm, so the paper's figure "
               f"lies between the two; the paper does not give the details of its linearisation, and the "
               f"difference cannot be traced further from its text." if unit_gain else '')
            + f" The `servo` model, tuned so that its identified G(s) is within 5 % of the paper's, loses "
            f"stability at {servo / 1e3:.2f} N/mm ({_relative(servo, PAPER_CRITICAL_STIFFNESS)}): an "
            f"identification fit over 0.1-50 Hz does not pin the phase near the 8-12 Hz crossover, which decides "
            f"stability, and the servo is third order with unity static gain.")
    lc = {case: named[f'fig16_0.1Hz_{case}'].result.get('sine', {}).get('limit_cycle_amplitude_m', math.nan)
          for case in ('uncompensated', 'friction', 'friction+lag', 'passivity')}
    fig16 = [row for row in rows if row[0] == 'Fig. 16a']
    differing = [row for row in fig16 if row[4].startswith('differs')]
    bullets.append(f"- Fig. 16a: measured limit-cycle amplitudes at 0.1 Hz: uncompensated "
                   f"{1e3 * lc['uncompensated']:.3f} mm, friction compensation {1e3 * lc['friction']:.3f} mm, "
                   f"friction + lag compensation {1e3 * lc['friction+lag']:.3f} mm, passivity control (b = 25, no "
                   f"friction compensation) {1e3 * lc['passivity']:.3f} mm. "
                   + ('All three reductions are within 10 points of the paper\'s.' if not differing else
                      'Differing from the paper by more than 10 points: '
                      + '; '.join(f"{row[1].split(', ')[-1]} {row[3].split(' (')[0]} against {row[2]}"
                                  for row in differing)
                      + ". The rig's friction here is the Coulomb stick-slip law that the friction compensator "
                        "assumes, whereas the paper's rig friction is more complex (its section 3.3)."))
    step = named['fig13_step10mm_b25'].result.get('step', {})
    settling, emulated = step.get('settling_time_s', math.nan), step.get('emulated_settling_time_s', math.nan)
    lags = {case: named[f'fig17_20Hz_{case}'].result.get('sine', {}).get('phase_lag_vs_emulated_deg', math.nan)
            for case in ('passivity', 'passivity+lag')}
    bullets.append(f"- Settling and phase (Fig. 13, 17): the emulated response is computed exactly from each run's "
                   f"parameters. With b = 25 (the paper does not state its b) the step settles in {_fmt(settling)} s "
                   f"against {_fmt(emulated)} s emulated ({_fmt(settling / emulated)}x; paper 0.99x). At 20 Hz "
                   f"passivity control alone lags the emulated response by {_fmt(lags['passivity'])} deg and with "
                   f"lag compensation by {_fmt(lags['passivity+lag'])} deg (paper 35.3 and 13.7 deg).")
    return bullets


def report_text(runs: list[Experiment], rows: list[tuple[str, str, str, str, str]], tables: list[Any],
                 quick: bool, wall: float) -> list[str]:
    named = by_name(runs)
    lines = ['# Passivity control for nonlinear real-time hybrid tests: the paper re-run in simulation', '',
             'Generated by `rtht report`' + (' --quick (shortened runs: numbers NOT comparable)' if quick else '')
             + f'; every number and figure comes from the bags of the runs below, through the real node graph '
             f'(five processes, lockstep). Total wall time {wall:.0f} s.', '',
             '## Our figures beside the paper\'s', '',
             '| figure | quantity | paper | ours | agreement |', '|---|---|---|---|---|']
    lines += [f'| {a} | {b} | {c} | {d} | {e} |' for a, b, c, d, e in rows]
    lines += ['', '### Where the simulation agrees and where it does not, and why', '']
    lines += discussion(named, rows, tables, quick) + ['']
    sections = [('Fig. 8: linear specimens, frequency response', 'fig8_frf.png'),
                ('Fig. 9a: step, linear 20 kN/m', 'fig9a_step_linear.png'),
                ('Fig. 9b: step, cubic specimen', 'fig9b_step_cubic.png'),
                ('Fig. 10: delay margin against stiffness', 'fig10_margins.png'),
                ('Fig. 11: cubic specimen sweep, b = 0, 1, 25', 'fig11_frf.png'),
                ('Fig. 12: net actuator energy', 'fig12_energy.png'),
                ('Fig. 13: step to 10 mm', 'fig13_step.png'),
                ('Fig. 14: impulse responses for a range of gains', 'fig14_impulse.png'),
                ('Fig. 16a: 0.1 Hz sine with friction', 'fig16_0.1Hz.png'),
                ('Fig. 16b: 30 Hz sine with friction', 'fig16_30Hz.png'),
                ('Fig. 17a: 0.1 Hz, passivity with and without lag compensation', 'fig17_0.1Hz.png'),
                ('Fig. 17b: 1 Hz', 'fig17_1Hz.png'),
                ('Fig. 17c: 20 Hz', 'fig17_20Hz.png')]
    for title, image in sections:
        lines += [f'## {title}', '', f'![{title}](figures/{image})', '']
    lines += ['## Delay margins (Fig. 10)', '', '```'] + [t.describe() for t in tables] + ['```', '',
              '## Runs', '', '| run | figure | outcome | steps | peak delta_e (J) | wall (s) |',
              '|---|---|---|---|---|---|']
    for run in runs:
        result = run.result
        lines.append(f"| {run.name} | {run.figure} | {result['outcome']} | {result['steps']} | "
                     f"{_fmt(result['energy'].get('peak_delta_e_J', math.nan))} | {run.wall:.1f} |")
    impulse = [named[n] for n in named if n.startswith('fig14_')]
    lines += ['', 'Impulse responses (Fig. 14): amplitude of x_P in the last second, by gain b:', '']
    for run in impulse:
        x_p = run.signals['x_P']
        tail = x_p[-int(run.result['rate']):] if x_p.size else x_p
        late = 1e3 * float(np.max(np.abs(tail))) if tail.size else 0.0
        lines.append(f"- {run.name.split('_b')[-1]} N s/(J m): {late:.4f} mm "
                     f"({run.result['outcome']})")
    return lines
