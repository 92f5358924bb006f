"""``rtht analyze``: the figures of merit of one recorded test (see :mod:`rtht_analysis.metrics`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rtht_analysis import metrics
from rtht_analysis.bag import TestBag, read_test_bag, summarise_bag
from rtht_analysis.emulated import emulated_displacement
from rtht_analysis.plotting import bode, pyplot, save
from rtht_common.errors import ConfigError


def analyse(bag_path: Path, values: dict[str, dict[str, Any]]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Summary dict (JSON-able) and the signals the plots need.

    ``values`` are the run's resolved loop parameters (``rtht_analysis.graph.resolve_graph``
    of the params the run used), from which the emulated response is computed.
    """
    bag = read_test_bag(bag_path)
    numerical = values['numerical']
    rate = float(numerical['rate'])
    summary = summarise_bag(bag)
    # In real time the rig samples on its own clock, one sample a period like the numerical
    # node but not exactly as many: the analysis pairs them sample by sample over the shorter.
    steps = min(int(summary['steps']), bag.traces['numerical_state']['x'].size,
                bag.traces['physical_feedback']['x'].size)
    x_n = bag.traces['numerical_state']['x'][:steps]
    x_p = bag.traces['physical_feedback']['x'][:steps]
    force = bag.traces['numerical_state']['excitation'][:steps]
    emulated = emulated_displacement(values, steps) if steps > 1 else np.zeros(steps)
    signals = {'t': np.arange(steps) / rate, 'x_N': x_n, 'x_P': x_p, 'emulated': emulated, 'f': force}
    energy = bag.traces['energy']
    signals['t_energy'] = np.arange(energy['delta_e'].size) / rate
    for name, column in (('e_P', 'e_physical'), ('e_N', 'e_numerical'), ('delta_e', 'delta_e'),
                         ('c_D', 'damper_rate'), ('f_D', 'damper_force'), ('b', 'gain')):
        signals[name] = energy[column]
    result: dict[str, Any] = {
        'bag': str(bag_path), 'rate': rate, 'outcome': summary['outcome'], 'reason': summary['reason'],
        'steps': steps, 'recorded_steps': summary['steps'], 'total_steps': summary['total_steps'],
        'bag_complete': summary['bag_complete'], **_stability(summary, x_p),
        'excitation': numerical['excitation.type'], 'mode': numerical['mode'],
    }
    if steps > 10 and np.std(x_n) > 0:
        fei = metrics.frequency_evaluation_index(x_n, x_p, rate)
        result['tracking'] = {
            'J1_delay_s': metrics.tracking_delay(x_n, x_p, rate),
            'J2_normalised_rms_error': metrics.normalised_rms_error(x_n, x_p),
            'J3_normalised_peak_error': metrics.normalised_peak_error(x_n, x_p),
            'fei_amplitude': fei.amplitude, 'fei_phase_deg': fei.phase_deg, 'fei_delay_s': fei.delay,
        }
    kind = numerical['excitation.type']
    if kind == 'sine' and steps > 10:
        frequency = float(numerical['excitation.frequency'])
        window = slice(steps // 2, steps)  # steady state: the second half
        ratio_e, lag_e = metrics.sine_response(emulated[window], x_p[window], frequency, rate)
        ratio_n, lag_n = metrics.sine_response(x_n[window], x_p[window], frequency, rate)
        result['sine'] = {
            'frequency_hz': frequency, 'window_s': [window.start / rate, steps / rate],
            'amplitude_ratio_vs_emulated': ratio_e, 'phase_lag_vs_emulated_deg': lag_e,
            'amplitude_ratio_vs_numerical': ratio_n, 'phase_lag_vs_numerical_deg': lag_n,
            'limit_cycle_amplitude_m': metrics.limit_cycle_amplitude(x_p[window], frequency, rate),
            'emulated_limit_cycle_amplitude_m': metrics.limit_cycle_amplitude(emulated[window], frequency, rate),
        }
    if kind == 'step' and steps > 10:
        hybrid = metrics.step_metrics(x_p, rate)
        ideal = metrics.step_metrics(emulated, rate)
        result['step'] = {
            'settling_time_s': hybrid.settling_time, 'overshoot': hybrid.overshoot, 'final_m': hybrid.final,
            'emulated_settling_time_s': ideal.settling_time, 'emulated_overshoot': ideal.overshoot,
            'steady_state_error_m': hybrid.final - ideal.final,
        }
    if kind == 'sweep' and steps > 100:
        sweep_law = dict(f_start=float(numerical['excitation.f_start']), f_end=float(numerical['excitation.f_end']),
                         duration=float(numerical['excitation.sweep_duration']))
        band = (max(sweep_law['f_start'], 0.1), sweep_law['f_end'])
        frequencies, hybrid_h = metrics.sweep_response(force, x_p, rate, band=band, **sweep_law)
        _, ideal_h = metrics.sweep_response(force, emulated, rate, band=band, **sweep_law)
        signals.update({'frequency': frequencies, 'H_hybrid': hybrid_h, 'H_emulated': ideal_h})
        peak = int(np.argmax(np.abs(hybrid_h)))
        peak_e = int(np.argmax(np.abs(ideal_h)))
        result['sweep'] = {
            'band_hz': list(band),
            'peak_db': float(20 * np.log10(np.abs(hybrid_h[peak]))), 'peak_hz': float(frequencies[peak]),
            'emulated_peak_db': float(20 * np.log10(np.abs(ideal_h[peak_e]))),
            'emulated_peak_hz': float(frequencies[peak_e]),
            'frequency_hz': frequencies.tolist(),
            'amplitude_db': (20 * np.log10(np.abs(hybrid_h))).tolist(),
            'phase_deg': np.degrees(np.unwrap(np.angle(hybrid_h))).tolist(),
        }
    if bag.dofs:
        from rtht_analysis.emulated import emulated_structure

        count = min(steps, bag.dofs['x'].shape[0])
        reference = emulated_structure(values, count) if count > 1 else np.zeros_like(bag.dofs['x'][:count])
        result['dofs'] = _dofs(bag, values, steps, x_n, x_p, reference)
        if values['rig_sim']['actuator.model'] == 'benchmark' and bag.dofs['x'].shape[1] >= 3 and steps > 60:
            from rtht_analysis.benchmark import bag_criteria

            result['benchmark'] = bag_criteria(bag, values, reference=reference)
    result['energy'] = _energies(bag, steps)
    result['timing'] = summary['timing']
    result['stability'] = loop_stability(values, summary['timing'], link=bool(bag.link_events),
                                         peak=float(summary['peak_abs_x_physical']))
    if summary['timing']:
        result['timing']['boundary'] = result['stability']
        signals['timings'] = bag.timings  # type: ignore[assignment]
    return result, signals


def _stability(summary: dict[str, Any], x_p: np.ndarray) -> dict[str, Any]:
    """``stable`` and over what: a finished test over the whole test, an aborted one is not; a bag
    that holds part of a test (interrupted, cut short) is judged on the steps it holds -- stable when
    x_P stayed finite and no interlock or limit ended it (it would have ended the test aborted)."""
    finite = bool(np.all(np.isfinite(x_p)))
    if summary['outcome'] == 'finished':
        return {'stable': finite, 'stable_over': 'the whole test'}
    if summary['outcome'] == 'aborted':
        return {'stable': False, 'stable_over': 'the whole test'}
    total = summary['total_steps']
    return {'stable': finite, 'stable_over': f"the {summary['steps']} steps recorded"
            + (f' of {total}' if total else '')}


def loop_stability(values: dict[str, dict[str, Any]], timing: dict[str, Any], *, link: bool,
                   peak: float) -> dict[str, Any]:
    """The stability boundary of the loop this run had (``rtht margins`` of its configuration, b = 0):
    with the link's delay in a lockstep distributed test, with the loop latency it measured in real
    time (which then includes any link), and where the specimen stands against it -- its stiffness
    (the describing-function stiffness at the run's peak |x_P| for a nonlinear one, paper Eq. 20's
    cubic law: k1 + 3/4 k3 A^2)."""
    from rtht_analysis.describing import specimen_stiffness
    from rtht_analysis.margins import margins_table
    from rtht_rig_sim.config import build_specimen

    realtime = bool(timing) and timing.get('mode') == 'realtime'
    latency = 1e-3 * float(timing['loop_latency_p99_ms']) if realtime else 0.0
    try:
        table = margins_table(values, low=1000.0, high=2000.0, points=2, latency=latency,
                              timing='realtime' if realtime else 'lockstep', link=link and not realtime)
    except ConfigError as error:
        return {'note': str(error)}
    rig = values['rig_sim']
    model = str(rig['specimen.model'])
    specimen = build_specimen(rig)
    stiffness = specimen_stiffness(specimen, offset=0.0, amplitude=peak if model != 'linear' else 0.0)
    at = f'{stiffness / 1e3:.3f} N/mm' + (f' at the peak |x_P| {1e3 * peak:.2f} mm' if model != 'linear' else '')
    if table.critical is None:
        sentence = f'{table.label()}: stable over the whole stiffness range; the {model} specimen is {at}'
        above = False
    else:
        above = stiffness > table.critical
        verdict = ('above it: this loop without passivity control is unstable with it' if above
                   else 'below it')
        sentence = (f'{table.label()}: unstable above k_P = {table.critical / 1e3:.3f} N/mm; the {model} specimen '
                    f'({at}) is {verdict}')
    return {'latency_used_s': latency, 'extra_delay_s': table.extra_delay, 'link': link and not realtime,
            'critical_stiffness_N_per_m': table.critical, 'critical_displacement_m': table.critical_displacement,
            'specimen_stiffness_N_per_m': stiffness, 'specimen_above_boundary': above, 'sentence': sentence}


def _dofs(bag: TestBag, values: dict[str, dict[str, Any]], steps: int, x_n: np.ndarray,
          x_p: np.ndarray, reference: np.ndarray) -> dict[str, Any]:
    """Per-DOF peak and RMS of a linear model's test against the monolithic structure
    (:func:`rtht_analysis.emulated.emulated_structure`), and the tracking error at the interface."""
    from rtht_numerical.config import build_model

    model = build_model(values['numerical'])
    count = reference.shape[0]
    measured = bag.dofs['x'][:count]
    rows = []
    for dof in range(model.size):
        x, ref = measured[:, dof], reference[:, dof]
        error = x - ref
        ref_rms = float(np.sqrt(np.mean(ref ** 2))) if count else 0.0
        error_rms = float(np.sqrt(np.mean(error ** 2))) if count else 0.0
        rows.append({'dof': dof, 'name': model.dof_names[dof] if model.dof_names else f'DOF {dof}',
                     'peak_m': float(np.max(np.abs(x))) if count else 0.0,
                     'rms_m': float(np.sqrt(np.mean(x ** 2))) if count else 0.0,
                     'reference_peak_m': float(np.max(np.abs(ref))) if count else 0.0, 'reference_rms_m': ref_rms,
                     'error_rms_m': error_rms,
                     'normalised_error_rms': error_rms / ref_rms if ref_rms > 0 else math.nan})
    tracking = x_p[:steps] - x_n[:steps]
    return {'interface_dof': model.interface, 'per_dof': rows,
            'interface_tracking_error_rms_m': float(np.sqrt(np.mean(tracking ** 2))) if tracking.size else 0.0,
            'interface_tracking_error_peak_m': float(np.max(np.abs(tracking))) if tracking.size else 0.0}


def _energies(bag: TestBag, steps: int) -> dict[str, Any]:
    energy = bag.traces['energy']
    state = bag.traces['numerical_state']
    if energy['delta_e'].size == 0:
        return {}
    peak_f_n = float(np.max(np.abs(state['interface_force'][:steps]))) if steps else 0.0
    peak_f_d = float(np.max(np.abs(energy['damper_force'])))
    return {
        'final_e_physical_J': float(energy['e_physical'][-1]), 'peak_e_physical_J': float(np.max(energy['e_physical'])),
        'final_e_numerical_J': float(energy['e_numerical'][-1]),
        'peak_e_numerical_J': float(np.max(energy['e_numerical'])),
        'final_delta_e_J': float(energy['delta_e'][-1]), 'peak_delta_e_J': float(np.max(energy['delta_e'])),
        'peak_damper_rate_Ns_per_m': float(np.max(energy['damper_rate'])),
        'peak_damper_force_N': peak_f_d, 'peak_interface_force_N': peak_f_n,
        # Paper 5.1: a damper force much larger than the numerical substructure force means b is excessive.
        'damper_to_interface_force_ratio': peak_f_d / peak_f_n if peak_f_n > 0 else math.nan,
    }


def timing_line(timing: dict[str, Any]) -> str:
    """One line of a ``summary.json`` timing block; for a test that ended before its clock measured a
    period (no timing report in the bag, or one of 0 periods: an early abort) it says so, every time."""
    if not timing or not timing.get('periods', 1):
        where = f"{timing['mode']} at {timing['rate_hz']:g} Hz: " if timing else ''
        return (f'timing: {where}nothing measured (the test ended before the clock completed a period and '
                'reported it)')
    return (f"timing: {timing['mode']} at {timing['rate_hz']:g} Hz, {timing['steps_per_second']:.0f} steps/s over "
            f"{timing['test_wall_time_s']:.2f} s; overruns {timing['overruns']} "
            f"({100 * timing['overrun_fraction']:.2f} %), late samples {timing['late_samples']}, period jitter "
            f"p99 {timing['period_jitter_p99_ms']:.3f} ms, loop latency p50/p99 "
            f"{timing['loop_latency_p50_ms']:.3f}/{timing['loop_latency_p99_ms']:.3f} ms"
            + (f"; link one-way delay p50/p99 {timing['link_delay_p50_ms']:.3f}/{timing['link_delay_p99_ms']:.3f} ms, "
               f"{timing['link_dropped']} dropped" if 'link_delay_p50_ms' in timing else ''))


def format_summary(result: dict[str, Any]) -> str:
    """Readable text of :func:`analyse`'s summary."""
    partial = not result.get('bag_complete', True)
    held = (f"{result['recorded_steps']} of {result['total_steps'] or '?'} steps" if partial
            else f"{result['steps']} steps")
    over = f" (over {result['stable_over']})" if partial else ''
    lines = [f"{result['bag']}: {result['outcome']}" + (f" ({result['reason']})" if result['reason'] else ''),
             f"  {held} at {result['rate']:g} Hz, {result['mode']} mode, "
             f"excitation {result['excitation']}, stable: {'yes' if result['stable'] else 'no'}{over}"
             + ('; the bag holds part of the test' if partial else '')]
    stability = result.get('stability', {})
    if 'sentence' in stability:
        lines.append(f"  stability of this run's loop (b = 0): {stability['sentence']}")
    elif 'note' in stability:
        lines.append(f"  stability of this run's loop: not modelled ({stability['note']})")
    tracking = result.get('tracking')
    if tracking:
        lines.append(f"  tracking x_P vs x_N: J1 delay {1e3 * tracking['J1_delay_s']:.3f} ms, "
                     f"J2 {100 * tracking['J2_normalised_rms_error']:.2f} %, "
                     f"J3 {100 * tracking['J3_normalised_peak_error']:.2f} %; FEI amplitude "
                     f"{tracking['fei_amplitude']:.3f}, phase {tracking['fei_phase_deg']:.2f} deg, "
                     f"delay {1e3 * tracking['fei_delay_s']:.3f} ms")
    sine = result.get('sine')
    if sine:
        lines.append(f"  sine {sine['frequency_hz']:g} Hz: x_P/emulated {sine['amplitude_ratio_vs_emulated']:.3f}, "
                     f"lag {sine['phase_lag_vs_emulated_deg']:.2f} deg; x_P/x_N "
                     f"{sine['amplitude_ratio_vs_numerical']:.3f}, lag {sine['phase_lag_vs_numerical_deg']:.2f} deg; "
                     f"limit cycle {1e3 * sine['limit_cycle_amplitude_m']:.4f} mm")
    step = result.get('step')
    if step:
        lines.append(f"  step: 2 % settling {step['settling_time_s']:.3f} s (emulated "
                     f"{step['emulated_settling_time_s']:.3f} s), overshoot {100 * step['overshoot']:.1f} % "
                     f"(emulated {100 * step['emulated_overshoot']:.1f} %), steady-state error "
                     f"{1e3 * step['steady_state_error_m']:.3f} mm")
    sweep = result.get('sweep')
    if sweep:
        lines.append(f"  sweep x_P/f: peak {sweep['peak_db']:.1f} dB at {sweep['peak_hz']:.2f} Hz (emulated "
                     f"{sweep['emulated_peak_db']:.1f} dB at {sweep['emulated_peak_hz']:.2f} Hz)")
    criteria = result.get('benchmark')
    if criteria:
        from rtht_analysis.benchmark import summary_table

        lines.append('  RTHS benchmark criteria (F4_evaluation.m; J1 ms, J2-J9 %):')
        lines.extend('  ' + line for line in summary_table({'this test': criteria}).splitlines())
    dofs = result.get('dofs')
    if dofs:
        lines.append(f"  per DOF against the monolithic structure (interface DOF {dofs['interface_dof']}; tracking "
                     f"error there RMS {1e3 * dofs['interface_tracking_error_rms_m']:.4f} mm, peak "
                     f"{1e3 * dofs['interface_tracking_error_peak_m']:.4f} mm):")
        for row in dofs['per_dof']:
            lines.append(f"    {row['name']}: peak {1e3 * row['peak_m']:.4f} mm (monolithic "
                         f"{1e3 * row['reference_peak_m']:.4f}), RMS {1e3 * row['rms_m']:.4f} mm (monolithic "
                         f"{1e3 * row['reference_rms_m']:.4f}), error RMS {100 * row['normalised_error_rms']:.2f} %")
    lines.append(f"  {timing_line(result.get('timing') or {})}")
    energy = result.get('energy')
    if energy:
        lines.append(f"  energy: e_P final {energy['final_e_physical_J']:.4g} J "
                     f"(peak {energy['peak_e_physical_J']:.4g}),"
                     f" e_N final {energy['final_e_numerical_J']:.4g} J, delta_e final "
                     f"{energy['final_delta_e_J']:.4g} J (peak {energy['peak_delta_e_J']:.4g}); peak c_D "
                     f"{energy['peak_damper_rate_Ns_per_m']:.4g} N s/m, peak f_D {energy['peak_damper_force_N']:.4g} N"
                     f" = {energy['damper_to_interface_force_ratio']:.3g} x peak f_N")
    return '\n'.join(lines)


def plot(result: dict[str, Any], signals: dict[str, np.ndarray], directory: Path) -> list[Path]:
    """PNG figures of one test: displacements against time (and the sweep's frequency response)."""
    plt = pyplot()
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    figure, axis = plt.subplots(figsize=(10, 4))
    axis.plot(signals['t'], 1e3 * signals['emulated'], lw=1.0, label='emulated (perfect actuator)')
    axis.plot(signals['t'], 1e3 * signals['x_N'], lw=0.7, label='x_N')
    axis.plot(signals['t'], 1e3 * signals['x_P'], lw=0.7, label='x_P')
    axis.set_xlabel('time (s)')
    axis.set_ylabel('displacement (mm)')
    axis.set_title(f"{result['excitation']} - {result['outcome']}")
    axis.legend(fontsize=8)
    paths.append(directory / 'displacement.png')
    save(figure, [axis], paths[-1])
    if signals.get('timings'):
        paths.append(directory / 'timing.png')
        plot_timing(signals['timings'], paths[-1])  # type: ignore[arg-type]
    if signals['t_energy'].size:
        paths.append(directory / 'energy.png')
        plot_energy(signals, paths[-1], title=f"{result['excitation']} - {result['outcome']}")
    if 'frequency' in signals:
        figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for label, values in (('emulated', signals['H_emulated']), ('hybrid x_P/f', signals['H_hybrid'])):
            bode(top, bottom, signals['frequency'], values, label=label)
        top.set_ylabel('x_P / f (dB re 1 m/N)')
        bottom.set_ylabel('phase (deg)')
        bottom.set_xlabel('frequency (Hz)')
        top.legend()
        paths.append(directory / 'frequency_response.png')
        save(figure, [top, bottom], paths[-1])
    return paths


def plot_energy(signals: dict[str, np.ndarray], path: Path, *, title: str) -> None:
    """The energy observer's record (paper section 2.1): e_P, e_N and delta_e; c_D; the gain b in force."""
    figure, (energies, damper, gain) = pyplot().subplots(3, 1, figsize=(10, 7.5), sharex=True)
    t = signals['t_energy']
    energies.plot(t, signals['e_P'], lw=0.8, label='e_P (physical)')
    energies.plot(t, signals['e_N'], lw=0.8, label='e_N (numerical)')
    energies.plot(t, signals['delta_e'], lw=1.0, label='delta_e = e_P - e_N')
    energies.set_ylabel('energy (J)')
    energies.set_title(title)
    energies.legend(fontsize=8)
    damper.plot(t, signals['c_D'], lw=0.8, color='tab:red')
    damper.set_ylabel('c_D (N s/m)')
    gain.plot(t, signals['b'], lw=1.0, color='tab:purple')
    gain.set_ylabel('b in force (N s/(J m))')
    gain.set_xlabel('time (s)')
    save(figure, [energies, damper, gain], path)


def plot_timing(reports: list[dict[str, Any]], path: Path) -> None:
    """Each node's timing reports over the test: overruns, late samples, and the loop latency."""
    figure, (counts, latency) = pyplot().subplots(2, 1, figsize=(10, 6), sharex=True)
    nodes = sorted({report['node'] for report in reports})
    for node in nodes:
        mine = [report for report in reports if report['node'] == node]
        t = [report['test_wall_time_s'] for report in mine]
        counts.plot(t, [report['late_samples'] for report in mine], marker='.', label=f'{node}: late samples')
        if any(report['overruns'] for report in mine):
            counts.plot(t, [report['overruns'] for report in mine], ls='--', marker='.', label=f'{node}: overruns')
        if node == 'numerical':
            latency.plot(t, [report['loop_latency_p50_ms'] for report in mine], marker='.', label='loop latency p50')
            latency.plot(t, [report['loop_latency_p99_ms'] for report in mine], marker='.', label='loop latency p99')
            latency.plot(t, [report['period_jitter_p99_ms'] for report in mine], marker='.',
                         label='period jitter p99')
    counts.set_ylabel('count (cumulative)')
    counts.set_title(f"Timing ({reports[-1]['mode']}, {reports[-1]['rate']:g} Hz)")
    counts.legend(fontsize=7)
    latency.set_ylabel('ms')
    latency.set_xlabel('wall time into the test (s)')
    latency.legend(fontsize=7)
    save(figure, [counts, latency], path)
