"""The report's comparison of the passivity controllers on the calibrated rig (reference loop).

The paper's gains (b = 1 and 25), the gain ``rtht tune`` chooses on the Fig. 11 sweep with the
weights (1, 1) over the default uncertainty corners, and time-domain passivity
(``passivity.method: po_pc``, no gain), each on the Fig. 11 sweep, the Fig. 13 step, the Fig. 14
impulse, the Fig. 16a limit cycle and the RTHS benchmark's case 4. The runs use the in-process
reference loop, which the integration tests hold equal to the node graph sample for sample; the
figures are :mod:`rtht_analysis.compare`'s.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from rtht_analysis import compare, tune
from rtht_analysis.graph import LOOP_NODES, GraphConfig, resolve_graph
from rtht_bringup.calibrate import merged
from rtht_bringup.config import load_config, shared_params
from rtht_common.errors import ConfigError

#: The weights the report's b is tuned with, and on which experiment.
TUNE_WEIGHTS = (1.0, 1.0)
TUNED_ON = 'the Fig. 11 sweep'
EXPERIMENTS = ('Fig. 11 sweep', 'Fig. 13 step', 'Fig. 14 impulse', 'Fig. 16a limit cycle', 'benchmark case 4')
KINDS = {'Fig. 11 sweep': 'sweep', 'Fig. 13 step': 'step', 'Fig. 14 impulse': 'impulse',
         'Fig. 16a limit cycle': 'sine', 'benchmark case 4': 'benchmark'}


def _rig() -> GraphConfig:
    return load_config([shared_params('rig_calibrated.yaml')], [])


def sweep_test(duration: float = 50.0) -> GraphConfig:
    """The Fig. 11 sweep on the calibrated rig: 15 N, 0.1 -> 50 Hz over ``duration``, no compensation."""
    test = load_config([shared_params('rig_calibrated.yaml'), shared_params('stability_sweep.yaml')], [])
    return merged(test, {'numerical': {'duration': duration, 'excitation.sweep_duration': duration}})


def experiment_configs(*, quick: bool) -> dict[str, GraphConfig]:
    """The four rig experiments (the report's own configurations of them); the benchmark is built apart."""
    rig = _rig()
    step_force = (1000.0 + 2130.0) * 0.01 + 1.4e6 * 0.01 ** 3  # 10 mm on the emulated system (Fig. 13)
    sine_force = 0.005 * abs(complex(1000.0 + 2130.0 - (2 * np.pi * 0.1) ** 2, 10.0 * 2 * np.pi * 0.1))
    return {
        'Fig. 11 sweep': sweep_test(2.0 if quick else 50.0),
        'Fig. 13 step': merged(rig, {'numerical': {'excitation.type': 'step', 'excitation.amplitude': step_force,
                                                   'duration': 1.0 if quick else 3.0},
                                     'transfer': {'friction_compensation.enabled': True}}),
        'Fig. 14 impulse': merged(rig, {'numerical': {'excitation.type': 'impulse', 'excitation.amplitude': 100.0,
                                                      'excitation.pulse_width': 0.01,
                                                      'duration': 1.0 if quick else 3.0}}),
        'Fig. 16a limit cycle': merged(rig, {'numerical': {'excitation.type': 'sine', 'excitation.frequency': 0.1,
                                                           'excitation.amplitude': sine_force,
                                                           'duration': 5.0 if quick else 60.0}}),
    }


def controllers(tuned: float | None) -> dict[str, dict[str, Any]]:
    """Label -> the passivity node's overrides of each controller compared."""
    out: dict[str, dict[str, Any]] = {'b = 1': {'b': 1.0}, 'b = 25': {'b': 25.0}}
    if tuned is not None:
        out[f'tuned b = {tuned:.4g}'] = {'b': tuned}
    out['PO/PC'] = {'method': 'po_pc'}
    return out


def _run_one(job: tuple[str, str, dict[str, Any], GraphConfig | None]) -> tuple[compare.Row, dict[str, np.ndarray]]:
    """One controller on one experiment: its row and (decimated) traces for the figure."""
    from rtht_analysis.reference import run_reference

    experiment, label, passivity, config = job
    if config is None:  # the RTHS benchmark, case 4, its own configuration and criteria
        return _benchmark(label, passivity), {}
    test = merged(config, {'passivity': passivity})
    values = resolve_graph(test, LOOP_NODES)
    run = run_reference(test)
    truth = tune.truth_of(values).displacement
    figures = compare.run_figures(KINDS[experiment], values['numerical'], run.traces, truth, run.rate)
    row = compare.Row(experiment, label, run.outcome, run.reason, figures)
    x_p = run.traces['physical_feedback']['x']
    every = max(1, x_p.size // 3000)
    signals = {'x_P': x_p[::every], 'delta_e': run.traces['energy']['delta_e'][::every],
               't': np.arange(0, x_p.size, every) / run.rate, 'emulated': truth[:x_p.size:every]}
    return row, signals


def _benchmark(label: str, passivity: dict[str, Any]) -> compare.Row:
    from rtht_bringup.benchmark import run_benchmark

    sets = [f'passivity.{name}={value}' for name, value in passivity.items()] + ['passivity.enabled=true']
    with tempfile.TemporaryDirectory() as directory:
        try:
            result = run_benchmark(4, Path(directory) / 'case4', graph=False, sets=sets, progress=None)
        except ConfigError as error:
            return compare.Row('benchmark case 4', label, 'aborted', str(error))
    return compare.Row('benchmark case 4', label, 'finished', '', dict(result.runs[0]['J']))


@dataclass
class Comparison:
    """What the report prints: the tuning behind the tuned b and each experiment's rows and traces."""

    tuning: tune.Tuning | None
    rows: dict[str, list[compare.Row]] = field(default_factory=dict)
    signals: dict[str, dict[str, dict[str, np.ndarray]]] = field(default_factory=dict)
    wall: float = 0.0
    quick: bool = False


def run_comparison(*, quick: bool = False, workers: int = 2, progress: IO[str] | None = sys.stdout) -> Comparison:
    """Tune b on the Fig. 11 sweep, then run every controller on every experiment (``quick``: short runs,
    the nominal rig only for the tuning, and no benchmark)."""
    started = time.monotonic()
    if progress is not None:
        print(f'comparison: tuning b on {TUNED_ON} (weights {TUNE_WEIGHTS[0]:g} {TUNE_WEIGHTS[1]:g})', file=progress,
              flush=True)
    tuning = tune.tune(sweep_test(2.0 if quick else 50.0), weights=tune.Weights(*TUNE_WEIGHTS), workers=workers,
                       groups=() if quick else tune.DEFAULT_GROUPS,
                       progress=None if progress is None else (lambda text: print(f'  {text}', file=progress,
                                                                                  flush=True)))
    configs: dict[str, GraphConfig | None] = {**experiment_configs(quick=quick)}
    if not quick:
        configs['benchmark case 4'] = None
    jobs = [(experiment, label, passivity, config) for experiment, config in configs.items()
            for label, passivity in controllers(tuning.gain).items()]
    if progress is not None:
        print(f'comparison: {len(jobs)} runs (reference loop)', file=progress, flush=True)
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as executor:
            results = list(executor.map(_run_one, jobs))
    else:
        results = [_run_one(job) for job in jobs]
    comparison = Comparison(tuning=tuning, quick=quick)
    for (experiment, label, _, _), (row, signals) in zip(jobs, results, strict=True):
        comparison.rows.setdefault(experiment, []).append(row)
        comparison.signals.setdefault(experiment, {})[label] = signals
    comparison.wall = time.monotonic() - started
    return comparison


def plot_comparison(comparison: Comparison, path: Path) -> None:
    """The Fig. 11 sweep's delta_e and the Fig. 13 step's x_P of each controller."""
    from rtht_analysis.plotting import pyplot, save

    plt = pyplot()
    figure, (energy, step) = plt.subplots(2, 1, figsize=(10, 7))
    for label, signals in comparison.signals.get('Fig. 11 sweep', {}).items():
        energy.plot(signals['t'], signals['delta_e'], lw=0.8, label=label)
    energy.set_xlabel('time (s)')
    energy.set_ylabel('delta_e (J)')
    energy.set_title('Fig. 11 sweep: energy added by the transfer system')
    energy.legend(fontsize=8)
    drawn = False
    for label, signals in comparison.signals.get('Fig. 13 step', {}).items():
        if not drawn:
            step.plot(signals['t'], 1e3 * signals['emulated'], 'k--', lw=1.0, label='emulated')
            drawn = True
        step.plot(signals['t'], 1e3 * signals['x_P'], lw=0.8, label=label)
    step.set_xlabel('time (s)')
    step.set_ylabel('x_P (mm)')
    step.set_title('Fig. 13 step to 10 mm (friction compensation on)')
    step.legend(fontsize=8)
    save(figure, [energy, step], path)


def section(comparison: Comparison, figure: str) -> list[str]:
    """The report's section: how b was tuned, each experiment's table and verdict, and the reading."""
    tuning = comparison.tuning
    lines = ['## Passivity control without trial and error: tuned b and PO/PC', '']
    if tuning is None or tuning.gain is None:
        lines += ['rtht tune found no gain of its range that finishes the Fig. 11 sweep at every corner.', '']
    else:
        chosen = tuning.chosen()
        assert chosen is not None
        smallest = ('' if tuning.smallest_stable is None else
                    f'; the smallest gain stable at every corner is {tuning.smallest_stable:.4g}')
        lines += [
            f'The tuned gain b = {tuning.gain:.4g} N s/(J m) is `rtht tune` on {TUNED_ON} with the weights '
            f'w_s = {TUNE_WEIGHTS[0]:g}, w_d = {TUNE_WEIGHTS[1]:g}, over b in [{tuning.low:g}, {tuning.high:g}] and '
            f'{len(tuning.corners)} uncertainty corner{"s" if len(tuning.corners) > 1 else ""} '
            f'({tuning.runs} reference runs, {tuning.wall:.0f} s); its worst cost there is '
            f'{chosen.cost(tuning.weights):.4g} (stability term {max(t.stability for t in chosen.terms.values()):.4g}, '
            f'distortion term {max(t.distortion for t in chosen.terms.values()):.4g}){smallest}.', '',
            'PO/PC is `passivity.method: po_pc` with its defaults (dead band 1e-4 J, clip 20000 N s/m): no gain.', '']
    if comparison.quick:
        lines += ['(quick: short runs, the tuning on the nominal rig only, no benchmark; not comparable.)', '']
    for experiment in EXPERIMENTS:
        rows = comparison.rows.get(experiment)
        if not rows:
            continue
        kind = KINDS[experiment]
        lines += [f'### {experiment}', '']
        if kind == 'step':
            emulated = next((r.figures['emulated_settling'] for r in rows if 'emulated_settling' in r.figures), None)
            if emulated is not None:
                lines += [f'The emulated system settles in {emulated:.3f} s.', '']
        if kind == 'sine':
            emulated = next((r.figures['emulated_limit_cycle'] for r in rows if 'emulated_limit_cycle' in r.figures),
                            None)
            if emulated is not None:
                lines += [f'The emulated system\'s residual after the drive and its harmonics: '
                          f'{1e3 * emulated:.3f} mm.', '']
        lines += compare.table(rows, kind) + ['', compare.verdict(rows, kind), '']
    lines += [f'![controllers compared]({figure})', '']
    lines += reading(comparison)
    lines += [f'The comparison took {comparison.wall:.0f} s (reference loop, tuning included).', '']
    return lines


def reading(comparison: Comparison) -> list[str]:
    """Where each controller wins and why, from the measured figures."""
    rows = {experiment: {r.controller: r for r in found} for experiment, found in comparison.rows.items()}
    out = ['**Where each serves.**', '']
    po_pc = [e for e, found in rows.items() if 'PO/PC' in found and found['PO/PC'].outcome == 'finished']
    total = [e for e, found in rows.items() if 'PO/PC' in found]
    rig = [e for e in rows if e != 'benchmark case 4']
    least = [e for e in rig if (winner := compare.best(list(rows[e].values()), 'max_delta_e')) is not None
             and winner.controller == 'PO/PC']
    carried = rows.get('Fig. 11 sweep', {}).get('PO/PC')
    out.append(f'- PO/PC finishes {len(po_pc)} of the {len(total)} experiments with no gain chosen, and adds the '
               f'least energy on {len(least)} of the {len(rig)} rig experiments. It dissipates, each period, the '
               'whole excess the observer sees (alpha = delta_e / (dT v_N^2)); so its damper is largest where '
               'v_N is small, at the turning points of the motion, where the clip holds it and carries the rest'
               + (f' (on the sweep the carried shortfalls sum to {carried.figures["carried_energy"]:.3g} J over '
                  'its steps)' if carried is not None and 'carried_energy' in carried.figures else '') + '.')
    sweep = rows.get('Fig. 11 sweep', {})
    low_energy = compare.best(list(sweep.values()), 'max_delta_e')
    accurate = compare.best(list(sweep.values()), 'frf_error')
    if low_energy is not None and accurate is not None:
        out.append(f'- On the sweep, {low_energy.controller} adds the least energy '
                   f'({low_energy.figures["max_delta_e"]:.3g} J) and {accurate.controller} tracks the emulated '
                   f'FRF best near resonance ({100 * accurate.figures["frf_error"]:.1f} %): the paper\'s law damps '
                   'in proportion to the energy already added, so a small b lets it build up before acting and a '
                   'large one acts early but, over the resonance, as a large damper.')
    step = rows.get('Fig. 13 step', {})
    emulated = next((r.figures.get('emulated_settling') for r in step.values() if 'emulated_settling' in r.figures),
                    None)
    settle = compare.best(list(step.values()), 'settling', target=emulated)
    if settle is not None:
        out.append(f'- On the step, {settle.controller} settles closest to the emulated system '
                   f'({settle.figures["settling"]:.3f} s against {emulated:.3f} s).')
    cycle = rows.get('Fig. 16a limit cycle', {})
    smallest = compare.best(list(cycle.values()), 'limit_cycle')
    if smallest is not None:
        out.append(f'- The friction limit cycle of Fig. 16a is smallest under {smallest.controller} '
                   f'({1e3 * smallest.figures["limit_cycle"]:.3f} mm).')
    bench = rows.get('benchmark case 4', {})
    tracking = compare.best(list(bench.values()), 'J4')
    if tracking is not None:
        out.append(f'- On the benchmark (case 4), {tracking.controller} gives the lowest J4 '
                   f'({tracking.figures["J4"]:.2f} %), the first floor against the reference structure.')
    out.append('- The tuned b is tuned on one experiment (the sweep) and carried to the others unchanged; tune '
               'it on the test you run (`rtht tune --params YOUR_TEST.yaml`) to have its weights hold there.')
    return out + ['']
