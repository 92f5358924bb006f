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

from rtht_analysis import calibration as cal
from rtht_analysis import metrics
from rtht_analysis.margins import PAPER_CRITICAL_DISPLACEMENT, PAPER_CRITICAL_STIFFNESS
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
    bag: str = ''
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


def plot_fig7(sweeps: list[cal.Sweep], path: Path) -> None:
    """Amplitude ratio and phase of ``x_P / x_command`` at each amplitude, with and without compensation."""
    plt = pyplot()
    figure, axes = plt.subplots(2, len(cal.AMPLITUDES), figsize=(14, 6), sharex=True, sharey='row')
    paper_frequencies = None
    for column, amplitude in enumerate(cal.AMPLITUDES):
        top, bottom = axes[0][column], axes[1][column]
        for sweep in sweeps:
            if sweep.amplitude != amplitude:
                continue
            frequencies, response = sweep.response()
            bode(top, bottom, frequencies, response,
                 label='with friction compensation' if sweep.compensated else 'without')
            if paper_frequencies is None:
                paper_frequencies = frequencies
        if paper_frequencies is not None:
            s = 2j * np.pi * paper_frequencies
            model = cal.PAPER_MODEL
            bode(top, bottom, paper_frequencies, model.b0 / (s ** 2 + model.a1 * s + model.a0), 'k--',
                 label="paper's G(s)")
        top.set_title(f'{1e3 * amplitude:g} mm')
        bottom.set_xlabel('frequency (Hz)')
    axes[0][0].set_ylabel('x_P / command (dB)')
    axes[1][0].set_ylabel('phase (deg)')
    axes[0][0].legend(fontsize=7)
    save(figure, list(axes.ravel()), path)


@dataclass(frozen=True)
class GainRow:
    """One gain of the Fig. 13/14 design study."""

    gain: float
    step_outcome: str
    settling: float
    overshoot: float
    emulated_settling: float
    impulse_outcome: str
    impulse_late_mm: float


def gain_study(named: dict[str, Experiment], gains: tuple[float, ...]) -> tuple[list[GainRow], float | None]:
    """Settling time and overshoot of the 10 mm step, and the impulse's last-second amplitude, by gain;
    with the gain whose settling time is closest to the emulated one (among finished steps)."""
    rows = []
    for gain in gains:
        step = named[f'fig13_step10mm_b{gain:g}']
        impulse = named[f'fig14_impulse_b{gain:g}']
        figures = step.result.get('step', {})
        x_p = impulse.signals.get('x_P', np.zeros(0))
        tail = x_p[-int(impulse.result['rate']):] if x_p.size else x_p
        rows.append(GainRow(gain, step.result['outcome'], figures.get('settling_time_s', math.nan),
                            figures.get('overshoot', math.nan), figures.get('emulated_settling_time_s', math.nan),
                            impulse.result['outcome'], 1e3 * float(np.max(np.abs(tail))) if tail.size else math.nan))
    finished = [row for row in rows if row.step_outcome == 'finished' and math.isfinite(row.settling)]
    if not finished:
        return rows, None
    best = min(finished, key=lambda row: abs(row.settling - row.emulated_settling))
    return rows, best.gain


#: Variants of the sensitivity study of Fig. 16a: label, rig_sim overrides (factors on the calibrated rig's
#: values, by name), compensator estimate factor.
SENSITIVITY: tuple[tuple[str, dict[str, float], float], ...] = (
    ('calibrated rig', {}, 1.0),
    ('F_S = F_C (no Stribeck drop)', {'friction.static': math.nan}, 1.0),
    ('F_S - F_C halved', {'friction.static': -0.5}, 1.0),
    ('F_S - F_C doubled', {'friction.static': -2.0}, 1.0),
    ('v_S halved', {'friction.stribeck_velocity': 0.5}, 1.0),
    ('v_S doubled', {'friction.stribeck_velocity': 2.0}, 1.0),
    ('compensator estimate -20 %', {}, 0.8),
    ('compensator estimate +20 %', {}, 1.2),
    ('bristles 10x stiffer (zeta 0.5)', {'friction.bristle_stiffness': 10.0,
                                         'friction.bristle_damping': math.sqrt(10.0)}, 1.0),
)


def _variant(rig: dict[str, Any], factors: dict[str, float]) -> dict[str, float]:
    """A sensitivity variant's rig_sim values: each factor times the rig's value; for ``friction.static`` a
    negative factor scales the Stribeck excess ``F_S - F_C`` (its magnitude) and nan sets ``F_S = F_C``."""
    out = {}
    for name, factor in factors.items():
        if name == 'friction.static':
            coulomb, static = float(rig['friction.coulomb']), float(rig['friction.static'])
            out[name] = coulomb if math.isnan(factor) else coulomb + abs(factor) * (static - coulomb)
        else:
            out[name] = factor * float(rig[name])
    return out
SENSITIVITY_CASES = ('uncompensated', 'friction', 'friction+lag', 'passivity')


@dataclass(frozen=True)
class SensitivityRow:
    """Limit-cycle amplitudes (m; nan when the run aborted) of the four Fig. 16a cases for one variant."""

    label: str
    amplitudes: dict[str, float]
    outcomes: dict[str, str]

    def reduction(self, case: str) -> float:
        return _reduction(self.amplitudes['uncompensated'], self.amplitudes[case])


def sensitivity(cases: dict[str, dict[str, dict[str, Any]]], *, frequency: float,
                variants: tuple[tuple[str, dict[str, float], float], ...] = SENSITIVITY) -> list[SensitivityRow]:
    """Fig. 16a limit cycles of each variant of the rig, by the in-process reference loop.

    ``cases`` are the four runs' full configurations (duration set). The reference loop
    reproduces the graph sample for sample (integration test), so this is the graph's
    answer without starting 36 sets of processes.
    """
    from rtht_analysis.reference import run_reference

    rows = []
    for label, rig, factor in variants:
        amplitudes, outcomes = {}, {}
        for case, config in cases.items():
            variant = {node: dict(values) for node, values in config.items()}
            variant['rig_sim'].update(_variant(variant['rig_sim'], rig))
            transfer = variant.setdefault('transfer', {})
            if transfer.get('friction_compensation.enabled'):
                transfer['friction_compensation.coulomb'] = factor * float(transfer['friction_compensation.coulomb'])
            run = run_reference(variant)
            x_p = run.traces['physical_feedback']['x']
            outcomes[case] = run.outcome
            amplitudes[case] = (metrics.limit_cycle_amplitude(x_p[x_p.size // 2:], frequency, run.rate)
                                if run.outcome == 'finished' else math.nan)
        rows.append(SensitivityRow(label, amplitudes, outcomes))
    return rows


def sensitivity_table(rows: list[SensitivityRow]) -> list[str]:
    """Markdown table of :func:`sensitivity` (reductions against the variant's own uncompensated run)."""
    lines = ['| variant | uncompensated limit cycle (mm) | friction | friction+lag | passivity (b = 25) |',
             '|---|---|---|---|---|']
    for row in rows:
        base = row.amplitudes['uncompensated']
        cells = []
        for case in SENSITIVITY_CASES[1:]:
            if row.outcomes[case] != 'finished':
                cells.append('aborted')
            elif not math.isfinite(base):
                cells.append(f'{1e3 * row.amplitudes[case]:.3f} mm')
            else:
                cells.append(f'{row.reduction(case):.0f} %')
        first = (f'{1e3 * base:.3f}' if math.isfinite(base)
                 else f"diverged ({row.outcomes['uncompensated']})")
        lines.append(f'| {row.label} | {first} | ' + ' | '.join(cells) + ' |')
    return lines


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


def describing_rows(describing: dict[str, Any]) -> list[tuple[str, str, str, str, str]]:
    """Rows of the describing-function analysis (:mod:`rtht_analysis.describing`): ``describing`` maps
    ``calibrated`` (the calibrated rig with friction compensation, as the paper's tests ran unless stated) and
    ``tf2`` (the paper's G(s)) to their b = 0 sweep boundary, ``fig16a`` to the uncompensated Fig. 16a drive."""
    rows = []
    for key, label in (('calibrated', 'calibrated rig with friction compensation'), ('tf2', "the paper's G(s)")):
        boundary = describing[key].boundary if key in describing else None
        if boundary is None:
            continue
        if boundary.loss_amplitude is None:
            ours, agree = 'stable up to the largest amplitude analysed', 'differs'
        else:
            from rtht_analysis.describing import specimen_stiffness
            from rtht_rig_sim.specimen import Specimen

            felt = specimen_stiffness(Specimen(model='cubic'), offset=0.0, amplitude=boundary.loss_amplitude)
            ours = (f'{1e3 * boundary.loss_amplitude:.1f} mm ({boundary.loss_tangent / 1e3:.2f} N/mm tangent, '
                    f'{felt / 1e3:.2f} N/mm felt by the oscillation)'
                    + ('; unstable from the smallest amplitude too' if boundary.unstable_small else ''))
            agree = (_relative(boundary.loss_amplitude, PAPER_CRITICAL_DISPLACEMENT)
                     + "; the paper's 8 mm is the tangent reading of the linear boundary")
        rows.append(('Fig. 10', f'b = 0 on the cubic specimen: amplitude above which an oscillation grows '
                     f'(describing function), {label}', '8 mm (2.4 N/mm tangent)', ours, agree))
    cycle = describing['fig16a'].cycle if 'fig16a' in describing else None
    if cycle is not None:
        if cycle.verdict == 'limit cycle':
            ours = f'limit cycle of {1e3 * cycle.amplitude:.3g} mm at {cycle.cycle_frequency:.1f} Hz'
        elif cycle.verdict == 'diverges above':
            ours = f'grows without bound above {1e3 * cycle.threshold:.3g} mm (no bounded limit cycle)'
        else:
            ours = cycle.verdict
        rows.append(('Fig. 16a', 'describing function along the 0.1 Hz drive, uncompensated',
                     'sustained limit cycle at the hybrid resonance', ours,
                     'agrees' if cycle.verdict == 'limit cycle' else 'differs'))
    return rows


def comparison_rows(named: dict[str, Experiment], tables: list[Any], *, sweeps: list[cal.Sweep],
                    targets: list[cal.Target], gain_match: float | None,
                    describing: dict[str, Any] | None = None) -> list[tuple[str, str, str, str, str]]:
    rows: list[tuple[str, str, str, str, str]] = []

    def outcome(name: str) -> str:
        return named[name].result['outcome']

    def met(prefix: str) -> bool:
        return all(t.met for t in targets if t.name.startswith(f'Fig. 7: {prefix}'))

    lags = cal.lag_table(sweeps)
    small, large = cal.AMPLITUDES[0], cal.AMPLITUDES[-1]
    if all((c, a) in lags for c in (False, True) for a in (small, large)):
        rows.append(('Fig. 7', 'mean phase lag 0.1-10 Hz, 0.5 / 2 mm, without friction compensation',
                     'largest at 0.5 mm, falls with amplitude',
                     f'{lags[(False, small)]:.1f} / {lags[(False, large)]:.1f} deg',
                     'agrees' if met('lag falls with amplitude, without') else 'differs'))
        rows.append(('Fig. 7', 'same with friction compensation', 'lower; 0.5 mm still markedly higher than 2 mm',
                     f'{lags[(True, small)]:.1f} / {lags[(True, large)]:.1f} deg '
                     f'(ratio {lags[(True, small)] / lags[(True, large)]:.2f})',
                     'agrees' if met('compensat') and met('lag falls with amplitude, with') else 'differs'))
    fit = [t for t in targets if t.name.startswith('Fig. 15')]
    if fit:
        rows.append(('Fig. 15', "G(s) identified on the 2 mm compensated sweep against the paper's", '< 2 dB, < 6 deg',
                     fit[0].value, 'agrees' if fit[0].met else 'differs'))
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
    rows.append(('Fig. 10', 'stiffness where the frictionless sampled loop (b = 0) loses stability, calibrated rig',
                 '2.4 N/mm (8 mm)', _boundary(servo),
                 f"{_relative(servo.critical, PAPER_CRITICAL_STIFFNESS)} (the calibration's target); "
                 f"{_relative(servo.critical, tf2.critical)} from the paper's printed G(s) in the same loop"))
    rows.append(('Fig. 10', "same with the paper's G(s) as the actuator (tf2)", '2.4 N/mm', _boundary(tf2),
                 _relative(tf2.critical, PAPER_CRITICAL_STIFFNESS)))
    rows += [row for row in describing_rows(describing or {}) if row[0] == 'Fig. 10']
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
    matched = f'b = {gain_match:g}' if gain_match is not None else 'no b settles'
    step = named[f'fig13_step10mm_b{gain_match:g}'].result.get('step', {}) if gain_match is not None else {}
    settling, emulated = step.get('settling_time_s', math.nan), step.get('emulated_settling_time_s', math.nan)
    rows.append(('Fig. 13', f'2 % settling time with passivity ({matched}, the gain closest to the emulated '
                 'settling) vs emulated', '0.674 s vs 0.684 s', f'{_fmt(settling)} s vs {_fmt(emulated)} s',
                 f'ratio {_fmt(settling / emulated)} (paper {0.674 / 0.684:.3g})'))
    error_mm = 1e3 * step.get('steady_state_error_m', math.nan)
    rows.append(('Fig. 13', 'steady-state error', '0.2 mm', f'{error_mm:.3f} mm',
                 'ours is the exact specimen model; the paper attributes its error to the fit'))
    rows.append(fig13_b0_row(named['fig13_step10mm_b0'].result, servo.critical))
    rows += fig16a_rows(named, describing or {})
    rows += fig16b_rows(named, describing)
    lags = {case: named[f'fig17_20Hz_{case}'].result.get('sine', {}).get('phase_lag_vs_emulated_deg', math.nan)
            for case in ('passivity', 'passivity+lag')}
    rows.append(('Fig. 17c', 'phase lag at 20 Hz vs emulated, passivity', '35.3 deg', f"{_fmt(lags['passivity'])} deg",
                 f"{lags['passivity'] - 35.3:+.1f} deg"))
    reduced = lags['passivity+lag'] < lags['passivity']
    rows.append(('Fig. 17c', 'phase lag at 20 Hz vs emulated, passivity+lag', '13.7 deg',
                 f"{_fmt(lags['passivity+lag'])} deg",
                 (f"lag compensation removes {_fmt(100 * (1 - lags['passivity+lag'] / lags['passivity']))} % of it "
                  f"(paper {100 * (1 - 13.7 / 35.3):.0f} %)") if reduced else 'lag compensation does not reduce it'))
    rows += [row for row in describing_rows(describing or {}) if row[0] == 'Fig. 16a']
    return rows


#: Below this spurious amplitude (m) a Fig. 16a run has no limit cycle (the calibration's min_peak).
NO_CYCLE = 5e-5
#: The paper's Fig. 16a reductions of the limit cycle (%).
PAPER_REDUCTIONS = {'friction': 24.5, 'friction+lag': 64.0, 'passivity': 95.0}


def _cycle_amplitude(describing: dict[str, Any], key: str) -> float | None:
    analysis = describing.get(key)
    cycle = analysis.cycle if analysis is not None else None
    return cycle.amplitude if cycle is not None and cycle.verdict == 'limit cycle' else None


def fig16a_rows(named: dict[str, Experiment], describing: dict[str, Any]) -> list[tuple[str, str, str, str, str]]:
    """Fig. 16a: each method's limit-cycle reduction, run beside the describing function's prediction.

    The describing function models friction and the compensators on the rig (b = 0), so for friction and
    friction+lag its own reduction is the reason a row agrees or differs; passivity control is a damper
    on the numerical substructure that the harmonic balance leaves out, so its row gives the energy the
    actuator added instead (peak delta_e), which the damper takes out.
    """
    rows: list[tuple[str, str, str, str, str]] = []
    base_run = named['fig16_0.1Hz_uncompensated'].result
    base = base_run.get('sine', {}).get('limit_cycle_amplitude_m', math.nan)
    base_df = _cycle_amplitude(describing, 'fig16a')
    for case, paper in PAPER_REDUCTIONS.items():
        result = named[f'fig16_0.1Hz_{case}'].result
        value = result.get('sine', {}).get('limit_cycle_amplitude_m', math.nan)
        if base_run['outcome'] != 'finished':
            rows.append(('Fig. 16a', f'limit-cycle reduction at 0.1 Hz, {case}', f'{paper:g} %',
                         f"n/a: uncompensated {base_run['outcome']}; {case} {1e3 * value:.3f} mm", 'differs'))
            continue
        reduction = _reduction(base, value)
        agreement = _agreement_points(reduction, paper)
        if case == 'passivity':
            energy = [named[f'fig16_0.1Hz_{c}'].result['energy'].get('peak_delta_e_J', math.nan)
                      for c in ('uncompensated', 'passivity')]
            reason = (f'; b = 25 (the paper does not state its Fig. 16 gain): the damper takes out the energy the '
                      f'actuator adds, peak delta_e {_fmt(energy[0])} J uncompensated, {_fmt(energy[1])} J with it')
        else:
            predicted = _cycle_amplitude(describing, f'fig16a_{case}')
            if base_df is None:
                reason = '; the describing function predicts no uncompensated limit cycle'
            elif predicted is None:
                verdict = describing[f'fig16a_{case}'].cycle.verdict if f'fig16a_{case}' in describing else 'n/a'
                reason = f'; describing function: {verdict} with {case} compensation (a 100 % reduction)'
            else:
                reason = (f'; describing function: {1e3 * predicted:.3f} mm against {1e3 * base_df:.3f} mm '
                          f'uncompensated, a {_fmt(_reduction(base_df, predicted))} % reduction')
        rows.append(('Fig. 16a', f'limit-cycle reduction at 0.1 Hz, {case}', f'{paper:g} %',
                     f'{_fmt(reduction)} % (uncompensated {1e3 * base:.3f} mm, {case} {1e3 * value:.3f} mm)',
                     agreement + reason))
    return rows


def fig16b_rows(named: dict[str, Experiment], describing: dict[str, Any] | None = None,
                ) -> list[tuple[str, str, str, str, str]]:
    """Fig. 16b at 30 Hz: no limit cycle, friction compensation like none, lag compensation tracking, passivity
    lagging (paper section 5.3), from the runs' spurious response and phase lag against the emulated system.

    A run that aborts is told with its reason, and why from the describing function: a sine switched on at
    ``f`` starts a free oscillation of the lightly damped emulated system at its resonance ``f_n`` of about
    ``X f / f_n`` (``X`` the drive's amplitude), and above the amplitude where the b = 0 loop on the cubic
    spring grows (the sweep boundary's loss amplitude) it does not decay.
    """
    cases = ('uncompensated', 'friction', 'friction+lag', 'passivity')
    results = {case: named[f'fig16_30Hz_{case}'].result for case in cases}
    sine = {case: result.get('sine', {}) for case, result in results.items()}
    aborted = [case for case in cases if results[case]['outcome'] != 'finished']
    low = named['fig16_0.1Hz_uncompensated'].result.get('sine', {}).get('limit_cycle_amplitude_m', math.nan)
    rows: list[tuple[str, str, str, str, str]] = []
    if aborted:
        boundary = (describing or {}).get('calibrated')
        loss = boundary.boundary.loss_amplitude if boundary is not None and boundary.boundary is not None else None
        start = 0.005 * 30.0 / EMULATED_RESONANCE_HZ
        grows = (f'above the {1e3 * loss:.1f} mm where the b = 0 loop on the cubic spring grows (describing function)'
                 if loss is not None else
                 'and the describing function gives no amplitude where the b = 0 loop on the cubic spring grows')
        why = (f'the 5 mm drive switched on at 30 Hz starts about {1e3 * start:.0f} mm at the '
               f'{EMULATED_RESONANCE_HZ:g} Hz resonance, {grows}')
        rows.append(('Fig. 16b', f'30 Hz sine, 5 mm on the emulated system: {", ".join(aborted)}', 'finishes',
                     '; '.join(f"{case} aborted: {results[case].get('reason', '')}" for case in aborted),
                     f'differs: {why}; ' + ', '.join(c for c in cases if c not in aborted) + ' finish'))
    base = 'uncompensated' if 'uncompensated' not in aborted else None
    if base is not None:
        high = sine[base].get('limit_cycle_amplitude_m', math.nan)
        rows.append(('Fig. 16b', 'spurious response at 30 Hz, uncompensated (what is left after the drive)',
                     'no limit cycle', f'{1e3 * high:.3f} mm against {1e3 * low:.3f} mm at 0.1 Hz',
                     'agrees' if high < 0.1 * low else 'differs'))
    lag = {case: sine[case].get('phase_lag_vs_emulated_deg', math.nan) if case not in aborted else math.nan
           for case in cases}
    shown = ' / '.join(f'{_fmt(lag[c])} deg' if c not in aborted else 'aborted' for c in cases)
    if aborted:
        agree = 'n/a: ' + ', '.join(aborted) + ' aborted'
        if not {'friction+lag', 'passivity'} & set(aborted):
            agree += ('; of the rest, lag compensation tracks' if abs(lag['friction+lag']) < 0.25 * abs(
                lag['passivity']) else '; of the rest, lag compensation does not track') + ' and passivity lags'
    else:
        agree = 'agrees' if (abs(lag['friction'] - lag['uncompensated']) < 0.25 * abs(lag['uncompensated'])
                             and abs(lag['friction+lag']) < 0.25 * abs(lag['uncompensated'])
                             and lag['passivity'] > 0.5 * lag['uncompensated']) else 'differs'
    rows.append(('Fig. 16b', 'phase lag at 30 Hz vs emulated: uncompensated / friction / friction+lag / passivity',
                 'friction like uncompensated; lag compensation tracks; passivity lags', shown, agree))
    return rows


#: The emulated system's natural frequency on the specimen's linear stiffness (Table 1: m = 1 kg,
#: k = 1 kN/m with k1 = 2.13 kN/m), Hz.
EMULATED_RESONANCE_HZ = round(math.sqrt(3130.0) / (2.0 * math.pi), 1)


def fig13_b0_row(result: dict[str, Any], boundary: float | None) -> tuple[str, str, str, str, str]:
    """Fig. 13 without passivity control: what the rig does at 10 mm, and why from the specimen's stiffness there.

    About a 10 mm offset the cubic spring's describing-function stiffness, ``k1 + 3 k3 x0^2 + 3/4 k3 A^2``,
    is at least its tangent ``k1 + 3 k3 x0^2`` at every oscillation amplitude A: where that tangent is above
    the frictionless boundary no amplitude decays, and friction (which only adds lag) cannot bound it.
    """
    from rtht_rig_sim.specimen import Specimen

    tangent = Specimen(model='cubic').tangent_stiffness(0.01)
    ours = result['outcome'] + (f": {result.get('reason', '')}" if result['outcome'] != 'finished' else '')
    if boundary is None:
        why = 'no boundary in the range'
    elif tangent > boundary:
        why = (f'the tangent stiffness at 10 mm, {tangent / 1e3:.2f} N/mm, is above the boundary '
               f'{boundary / 1e3:.2f} N/mm: no oscillation decays there, so it grows to the interlock '
               'rather than a limit cycle')
    else:
        why = (f'the tangent stiffness at 10 mm, {tangent / 1e3:.2f} N/mm, is below the boundary '
               f'{boundary / 1e3:.2f} N/mm: friction\'s lag decides')
    agree = 'agrees' if result['outcome'] == 'finished' else 'differs'
    return ('Fig. 13', 'step to 10 mm without passivity control (b = 0)', 'sustained limit cycle', ours,
            f'{agree}: {why}')


def sensitivity_sentence(rows: list[SensitivityRow], *, boundary: float | None, stiffness: float) -> str:
    """What the sensitivity table says about the uncompensated Fig. 16a run, from its rows."""
    variants = rows[1:]
    diverging = [row for row in variants if row.outcomes['uncompensated'] != 'finished']
    text = (f'- Sensitivity (Fig. 16a table below): of {len(variants)} variants of the rig, one change each, '
            f'{len(diverging)} diverge without compensation (the interlock ends them)')
    quiet = [row for row in variants if row.outcomes['uncompensated'] == 'finished'
             and row.amplitudes['uncompensated'] < NO_CYCLE]
    if quiet:
        text += (f'; {len(quiet)} have no limit cycle (' + ', '.join(row.label for row in quiet)
                 + f': under {1e3 * NO_CYCLE:g} mm): the oscillation grows only above a threshold, and their '
                 'drive reversals do not kick it there')
    if not diverging:
        return text + '.'
    text += ' (' + ', '.join(row.label for row in diverging) + ')'
    if boundary:
        text += (f". So the calibrated rig's bounded uncompensated response is not robust: its linear loop at "
                 f'{stiffness / 1e3:.2f} N/mm is only {100 * (1 - stiffness / boundary):.1f} % below the boundary '
                 f'({boundary / 1e3:.2f} N/mm), and the oscillation a reversal of the drive excites decays or grows '
                 'with details of the friction law')
    parts = []
    for case in SENSITIVITY_CASES[1:]:
        held = [row.amplitudes[case] for row in diverging if row.outcomes[case] == 'finished']
        if held:
            parts.append(f'{case} holds {len(held)} of {len(diverging)} of them bounded '
                         f'({1e3 * min(held):.3f}-{1e3 * max(held):.3f} mm)')
        else:
            parts.append(f'{case} none of them')
    return text + '. Where it diverges, ' + '; '.join(parts) + '.'


def discussion(named: dict[str, Experiment], rows: list[tuple[str, str, str, str, str]], tables: list[Any],
               quick: bool, *, gain_match: float | None = None,
               sensitivity_rows: list[SensitivityRow] | None = None,
               describing: dict[str, Any] | None = None) -> list[str]:
    """Discussion bullets written from the measured outcomes (never from expectations)."""
    bullets = []
    if quick:
        bullets.append('- This is a `--quick` report: every run was cut to 1-2 s, so sweeps do not reach the '
                       'resonance, steps do not settle and 0.1 Hz sines do not complete a cycle; the gain study '
                       'runs three gains, and the runs use the composed process. Only the pipeline is exercised; '
                       'run `rtht report` for the comparison.')
    calibration = [row for row in rows if row[0] in ('Fig. 7', 'Fig. 15')]
    if calibration:
        bullets.append('- The rig of Fig. 7 and 11-17 is `rig_calibrated.yaml`, fitted by `rtht calibrate --targets '
                       'calibration_targets.yaml`: the servo\'s damping puts the frictionless loop\'s boundary at '
                       "Fig. 10's 2.4 N/mm, with the static gain and natural frequency of the paper's G(s), and "
                       'LuGre friction chosen to meet every target (section "Calibration" below). '
                       'Calibration targets: '
                       + '; '.join(f'{row[1]}: {row[3]} ({row[4]})' for row in calibration) + '.')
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
            + f" The calibrated rig (friction left out of the linear model) loses stability at "
              f"{servo / 1e3:.2f} N/mm, Fig. 10's figure, to which it is calibrated (a chosen reading: the "
              f"paper's printed G(s) was identified with the rig's friction and carries some of its lag), "
              f"{_relative(servo, tf2)} from the paper's printed G(s) in the same loop.")
    described = {row[1]: row for row in describing_rows(describing or {})}
    if described:
        bullets.append('- Describing function (friction and the cubic spring by harmonic balance, `rtht margins '
                       '--describing-function`, section below): '
                       + '; '.join(f'{name}: {row[3]}' for name, row in described.items())
                       + ". An oscillation of amplitude A on the cubic spring feels its describing-function "
                         "stiffness k1 + 3/4 k3 A^2, not the tangent k1 + 3 k3 A^2 at its peak: the loop loses "
                         "stability where the former reaches the linear boundary, and the paper's 2.4 N/mm is the "
                         "tangent stiffness there. The Fig. 10 rows above read the linear boundary as a tangent "
                         "stiffness, which puts the same loop's loss at a smaller amplitude.")
    lc = {case: named[f'fig16_0.1Hz_{case}'].result.get('sine', {}).get('limit_cycle_amplitude_m', math.nan)
          for case in ('uncompensated', 'friction', 'friction+lag', 'passivity')}
    outcomes = {case: named[f'fig16_0.1Hz_{case}'].result['outcome'] for case in lc}
    fig16 = [row for row in rows if row[0] == 'Fig. 16a']
    differing = [row for row in fig16 if row[4].startswith('differs')]
    amplitudes = ', '.join(f'{case} {1e3 * value:.3f} mm' + ('' if outcomes[case] == 'finished' else
                                                             f' ({outcomes[case]})') for case, value in lc.items())
    text = (f'- Fig. 16a: the uncompensated limit cycle is a calibration target; the three reductions are '
            f'predictions of the calibrated rig (nothing was tuned on them). Spurious response at '
            f'0.1 Hz (what is left of x_P after the drive and its harmonics, second half): {amplitudes}. ')
    if not differing:
        text += "All three reductions are within 10 points of the paper's."
    else:
        text += ('Differing from the paper by more than 10 points: '
                 + '; '.join(f"{row[1].split(', ')[-1]}: ours {row[3].split(' (')[0]} against {row[2]}"
                             for row in differing) + ' (each row gives the describing function\'s reason). ')
        if outcomes['uncompensated'] == 'finished' and lc['uncompensated'] < 0.1e-3:
            text += ('The calibrated rig does not limit-cycle without compensation: its LuGre friction sticks '
                     'and slips at each reversal of the 0.1 Hz drive, but the loop at 2.13 N/mm is linearly stable and '
                     'the oscillation the slip excites decays, so the reductions compare small residuals. '
                     'The sensitivity table shows what decides it.')
        elif outcomes['uncompensated'] != 'finished':
            text += ('Without compensation the calibrated rig does not settle on a limit cycle: the oscillation '
                     'excited at a reversal grows until the interlock ends the test, because the cubic specimen '
                     'stiffens the loop past its boundary as it grows.')
    bullets.append(text)
    if sensitivity_rows:
        bullets.append(sensitivity_sentence(sensitivity_rows, boundary=tables[0].critical, stiffness=tables[0].k1))
    step = named[f'fig13_step10mm_b{gain_match:g}'].result.get('step', {}) if gain_match is not None else {}
    settling, emulated = step.get('settling_time_s', math.nan), step.get('emulated_settling_time_s', math.nan)
    lags = {case: named[f'fig17_20Hz_{case}'].result.get('sine', {}).get('phase_lag_vs_emulated_deg', math.nan)
            for case in ('passivity', 'passivity+lag')}
    bullets.append(f"- Settling and phase (Fig. 13, 17): the emulated response is computed exactly from each run's "
                   f"parameters. The paper does not state its b; the design study below picks the gain whose 2 % "
                   f"settling is closest to the emulated one, b = {_fmt(gain_match)}: the step settles in "
                   f"{_fmt(settling)} s against {_fmt(emulated)} s emulated ({_fmt(settling / emulated)}x; paper "
                   f"0.99x). At 20 Hz passivity control (b = 25) alone lags the emulated response by "
                   f"{_fmt(lags['passivity'])} deg and with lag compensation by {_fmt(lags['passivity+lag'])} deg "
                   f"(paper 35.3 and 13.7 deg).")
    return bullets


def gain_table(rows: list[GainRow], match: float | None) -> list[str]:
    """Markdown table of the Fig. 13/14 design study."""
    lines = ['| b (N s/(J m)) | step | 2 % settling (s) | overshoot | emulated settling (s) | impulse | '
             'impulse, last second (mm) |', '|---|---|---|---|---|---|---|']
    for row in rows:
        mark = ' (matches the emulated settling)' if row.gain == match else ''
        lines.append(f'| {row.gain:g}{mark} | {row.step_outcome} | {_fmt(row.settling)} | '
                     f'{_fmt(100 * row.overshoot)} % | {_fmt(row.emulated_settling)} | {row.impulse_outcome} | '
                     f'{_fmt(row.impulse_late_mm)} |')
    return lines


def report_text(runs: list[Experiment], rows: list[tuple[str, str, str, str, str]], tables: list[Any],
                quick: bool, wall: float, *, calibration: str = '', gains: tuple[list[GainRow], float | None]
                = ([], None), sensitivity_rows: list[SensitivityRow] | None = None,
                sensitivity_note: str = '', describing: dict[str, Any] | None = None) -> list[str]:
    named = by_name(runs)
    lines = ['# Passivity control for nonlinear real-time hybrid tests: the paper re-run in simulation', '',
             'Generated by `rtht report`' + (' --quick (shortened runs: numbers NOT comparable)' if quick else '')
             + f'; every number and figure comes from the bags of the runs below, through the real node graph '
             f'({"the composed process" if quick else "five processes"}, lockstep). Total wall time {wall:.0f} s.',
             '',
             '## Our figures beside the paper\'s', '',
             '| figure | quantity | paper | ours | agreement |', '|---|---|---|---|---|']
    lines += [f'| {a} | {b} | {c} | {d} | {e} |' for a, b, c, d, e in rows]
    lines += ['', '### Where the simulation agrees and where it does not, and why', '']
    lines += discussion(named, rows, tables, quick, gain_match=gains[1], sensitivity_rows=sensitivity_rows,
                        describing=describing) + ['']
    lines += ['## Fig. 7: actuator with the specimen, swept at 0.5-2 mm, with and without friction compensation', '',
              '![Fig. 7](figures/fig7_actuator.png)', '',
              '## Calibration (Fig. 7, 10, 11, 15 and 16a)', '',
              'Every target of `calibration_targets.yaml`, measured afresh on `rig_calibrated.yaml` through the '
              'reference loop (equal to the graph sample for sample) and the describing function: what `rtht '
              'calibrate --targets` fitted the rig to.', '',
              '```', calibration, '```', '',
              '## Fig. 13 and 14: the gain b as a design choice', '',
              'Step to 10 mm with friction compensation (Fig. 13) and 100 N, 10 ms impulse without it (Fig. 14), '
              'on the calibrated rig, by gain:', '']
    lines += gain_table(*gains) + ['']
    if sensitivity_rows:
        lines += ['## Fig. 16a: sensitivity of the limit-cycle reductions', '', sensitivity_note, '']
        lines += sensitivity_table(sensitivity_rows) + ['']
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
    if describing:
        lines += ['## Describing function: the friction limit cycle and the sweep boundary (Fig. 10, 16a)', '',
                  '![describing function](figures/describing.png)', '']
        titles = {'fig16a': 'calibrated rig, uncompensated, along the Fig. 16a drive',
                  'fig16a_friction': 'calibrated rig, friction compensation, along the Fig. 16a drive',
                  'fig16a_friction+lag': 'calibrated rig, friction and inverse-model compensation, along the '
                                         'Fig. 16a drive',
                  'calibrated': 'calibrated rig with friction compensation, b = 0 sweep',
                  'tf2': "the paper's G(s), b = 0 sweep"}
        for key, analysis in describing.items():
            lines += [f'{titles.get(key, key)}:', '', '```', analysis.describe(), '```', '']
    lines += ['## Delay margins (Fig. 10)', '', '```'] + [t.describe() for t in tables] + ['```', '',
              '## Runs', '', '| run | figure | outcome | steps | peak delta_e (J) | wall (s) |',
              '|---|---|---|---|---|---|']
    for run in runs:
        result = run.result
        lines.append(f"| {run.name} | {run.figure} | {result['outcome']} | {result['steps']} | "
                     f"{_fmt(result['energy'].get('peak_delta_e_J', math.nan))} | {run.wall:.1f} |")
    return lines
