"""``rtht calibrate``: fit the simulated rig to the paper's figures, or calibrate it on recorded sweeps.

Two ways in. With ``--targets FILE`` alone (:func:`fit_to_targets`) the rig is fitted to the
targets file by :mod:`rtht_analysis.rig_fit` (the reference loop, equal to the graph sample for
sample); that is how ``rig_calibrated.yaml`` is made. With bags (or ``--record DIR``, which runs
the eight Fig. 7 sweeps through the graph first, one ``rtht run`` each) the servo is derived
from the G(s) identified on the recorded sweeps and the friction level fitted back from them
(:mod:`rtht_analysis.calibration`): a lab's own rig. Either writes the calibrated ``rig_sim`` (and
the compensator's Coulomb estimate) as a params file, and only when every target is met.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from rtht_analysis import calibration as cal
from rtht_analysis import rig_fit
from rtht_analysis.bag import read_test_bag
from rtht_analysis.calibration_targets import Targets, load_targets
from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.identify import Identification, identify
from rtht_analysis.margins import sampled_loop
from rtht_bringup.config import load_config, run_values
from rtht_bringup.launcher import run_test
from rtht_common.errors import ConfigError


def sweep_name(amplitude: float, compensated: bool) -> str:
    """Run directory of one sweep, e.g. ``fig7_0.5mm_compensated``."""
    return f"fig7_{1e3 * amplitude:g}mm_{'compensated' if compensated else 'uncompensated'}"


def merged(base: dict[str, dict[str, Any]], extra: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``base`` with ``extra``'s values per node on top (neither is changed)."""
    out = {node: dict(values) for node, values in base.items()}
    for node, values in extra.items():
        out.setdefault(node, {}).update(values)
    return out


def record_sweeps(params: Sequence[Path], sets: Sequence[str], out: Path, *, duration: float = 50.0,
                  progress: IO[str] | None = sys.stderr) -> list[Path]:
    """Run the eight Fig. 7 sweeps of the rig of ``params``; return their bags (progress on ``progress``)."""
    rig = load_config(list(params), list(sets))
    bags = []
    for compensated in (False, True):
        for amplitude in cal.AMPLITUDES:
            config = merged(rig, cal.sweep_config(amplitude, compensated=compensated, duration=duration))
            name = sweep_name(amplitude, compensated)
            if progress is not None:
                print(f'rtht calibrate: sweep {len(bags) + 1} of {2 * len(cal.AMPLITUDES)}: {name} ({duration:g} s)',
                      file=progress, flush=True)
            bag = run_test(config, out / name, progress=progress, label=f'sweep {name}').bag
            if bag is None:  # only a site-B run leaves no bag; a sweep runs on one host
                raise RuntimeError(f'sweep {name} left no bag')
            bags.append(bag)
    return bags


def read_sweep(bag: Path) -> tuple[cal.Sweep, dict[str, dict[str, Any]]]:
    """A recorded sweep and the resolved parameters of its run (``params.yaml`` beside the bag)."""
    values = run_values(bag)
    traces = read_test_bag(bag).traces
    steps = min(traces['actuator_command']['x'].size, traces['physical_feedback']['x'].size)
    numerical = values['numerical']
    sweep = cal.Sweep(amplitude=float(numerical['excitation.amplitude']),
                      compensated=bool(values['transfer']['friction_compensation.enabled']),
                      rate=float(numerical['rate']), command=traces['actuator_command']['x'][:steps],
                      force_feedforward=traces['actuator_command']['force_feedforward'][:steps],
                      position=traces['physical_feedback']['x'][:steps])
    return sweep, values


@dataclass
class Calibration:
    """What ``rtht calibrate`` found: sweeps, identified G(s), servo, friction fit, boundaries, targets."""

    sweeps: list[cal.Sweep]
    identification: Identification
    servo: dict[str, float]
    fit: cal.FrictionFit | None
    boundary: float | None
    targets: list[cal.Target]
    rig: dict[str, Any]
    fit_law: str = ''
    friction: dict[str, Any] = field(default_factory=dict)

    def params(self) -> dict[str, dict[str, Any]]:
        """The calibrated rig as params: the servo, the friction model and the compensator's estimate."""
        rig = {'actuator.model': 'servo', **self.servo, **self.friction}
        return {'rig_sim': rig,
                'transfer': {'friction_compensation.coulomb': float(self.friction['friction.coulomb'])}}


def _loop_boundary(rig: dict[str, Any], numerical: dict[str, Any]) -> float | None:
    hybrid = {key: numerical[key] for key in ('rate', 'mass', 'damping', 'stiffness')}
    return sampled_loop({'rig_sim': dict(rig), 'numerical': hybrid,
                         'transfer': {'compensator': 'none', 'friction_compensation.enabled': False}}
                        ).critical_stiffness()


def model_rig(rig: dict[str, Any], shape: dict[str, Any] | None) -> dict[str, Any]:
    """``rig`` with the friction law of ``shape`` (its friction.* values; the fit keeps their shape
    and finds the level); without ``shape``, the rig's own law."""
    if shape is None:
        if not float(rig['friction.coulomb']) > 0.0:
            raise ValueError('the recorded rig has no friction law to fit: give one with --friction-law FILE '
                             '(e.g. rig_calibrated.yaml)')
        return rig
    friction = {key: value for key, value in shape.items() if key.startswith('friction.')}
    return resolve_graph({'rig_sim': {**rig, **friction}}, LOOP_NODES)['rig_sim']


def calibrate(bags: Sequence[Path], *, fit: bool = True, shape: dict[str, Any] | None = None,
              targets: Targets | None = None, progress: IO[str] | None = None) -> Calibration:
    """Identify G(s) on the largest compensated sweep, derive the servo, fit the friction level, check the targets.

    ``targets``: the Fig. 7, 10 and 15 targets (default: the paper's). ``shape``: the ``rig_sim`` values
    whose friction law (model, ``F_S / F_C``, ``v_S``, bristles)
    is fitted; by default that of the recorded runs' ``rig_sim`` (a real rig's driver has none:
    pass ``rig_calibrated.yaml``'s). ``progress``: each phase is told there as it starts.
    """
    def phase(text: str) -> None:
        if progress is not None:
            print(f'rtht calibrate: {text}', file=progress, flush=True)

    read = [read_sweep(bag) for bag in bags]
    if fit and shape is None:  # refused in one line before any progress (a rig driver's bags have no law)
        model_rig(read[0][1]['rig_sim'], None)
    phase(f'read {len(bags)} sweeps')
    sweeps = [sweep for sweep, _ in read]
    compensated = [item for item in read if item[0].compensated] or read
    reference, values = max(compensated, key=lambda item: item[0].amplitude)
    rig = values['rig_sim']
    phase(f'identifying G(s) on the {1e3 * reference.amplitude:g} mm sweep')
    identification = identify(reference.command, reference.position, reference.rate)
    servo = cal.servo_from_model(identification.model, mass=float(rig['actuator.mass']),
                                 specimen_stiffness=float(rig['specimen.stiffness']))
    calibrated_rig = resolve_graph({'rig_sim': {**rig, **servo}}, LOOP_NODES)['rig_sim']
    friction_fit, law = None, ''
    friction = {key: value for key, value in rig.items() if key.startswith('friction.')}
    if fit:
        fitted_rig = model_rig(calibrated_rig, shape)
        law = str(fitted_rig['friction.model'])
        phase(f'fitting the {law} friction level on {len(sweeps)} sweeps (reference-loop runs)')
        friction_fit = cal.fit_friction(sweeps, fitted_rig,
                                        duration=float(values['numerical']['excitation.sweep_duration']))
        friction = {**{key: value for key, value in fitted_rig.items() if key.startswith('friction.')},
                    **friction_fit.values}
    spec = targets if targets is not None else Targets()
    ident = spec.identification
    phase('checking the targets (the frictionless loop\'s stability boundary, Fig. 7, Fig. 15)')
    boundary = _loop_boundary(calibrated_rig, values['numerical'])
    found = cal.targets(sweeps, identified=identification.model, boundary=boundary,
                        goal=spec.boundary.critical_stiffness, tolerance=spec.boundary.tolerance,
                        marked_ratio=spec.actuator.marked_ratio,
                        reference=cal.SecondOrderModel(b0=ident.numerator, a1=ident.a1, a0=ident.a0))
    return Calibration(sweeps=sweeps, identification=identification, servo=servo, fit=friction_fit,
                       boundary=boundary, targets=found, rig=dict(rig), fit_law=law, friction=friction)


def describe(result: Calibration) -> str:
    """Text report of a calibration: the G(s), the servo, the friction fit and the targets."""
    lines = [f'identified on the {1e3 * max(s.amplitude for s in result.sweeps if s.compensated):g} mm '
             f'compensated sweep: {result.identification.model.describe()}',
             'servo from G(s): ' + ', '.join(f'{key} = {value:.6g}' for key, value in result.servo.items())]
    if result.fit is not None:
        lines.append(f"friction level of the {result.fit_law} law fitted on the records below 10 Hz (its shape held): "
                     + ', '.join(f'{key} = {value:.4g}' for key, value in result.fit.values.items())
                     + f' ({result.fit.evaluations} evaluations)')
        lines.append('phase residual by sweep (deg RMS over 0.1-10 Hz): '
                     + ', '.join(f"{1e3 * a:g} mm {'comp' if c else 'raw'} {r:.3f}"
                                 for (c, a), r in sorted(result.fit.residual_deg.items())))
    lines += ['', cal.describe_targets(result.targets)]
    return '\n'.join(lines)


def read_targets(path: Path) -> Targets:
    """The targets file at ``path`` (ConfigError in one line naming the file, the line and the key)."""
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise ConfigError(f'{path}: {error.strerror}') from None
    return load_targets(text, source=str(path))


def fit_to_targets(targets: Targets, *, workers: int = 2, progress: IO[str] | None = sys.stderr) -> rig_fit.Fit:
    """:func:`rtht_analysis.rig_fit.fit` with its progress on ``progress``."""
    def tell(text: str) -> None:
        if progress is not None:
            print(f'rtht calibrate: {text}', file=progress, flush=True)

    return rig_fit.fit(targets, workers=workers, progress=tell)


def _shown(path: Path) -> str:
    """``path`` relative to the working directory when it lies under it (a header that names no home)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def fit_header(result: rig_fit.Fit, targets_path: Path) -> str:
    """The comment block of a fitted params file: how it was made and what each target measured."""
    chosen = result.chosen
    lines = ["The paper's rig (Copley STA2508S with the spring specimen), fitted to its figures by",
             f'  rtht calibrate --targets {_shown(targets_path)} --params-out <this file>',
             'Generated: do not edit by hand; change the targets and run it again. SI units throughout.',
             'Servo: the frictionless second-order response on the specimen spring has the identified',
             "G(s)'s static gain and natural frequency and the damping that puts the frictionless loop's",
             'boundary at the Fig. 10 target (rtht_analysis.rig_fit).',
             f'Friction: {chosen.rig["friction.model"]}, {chosen.candidate.describe()}, chosen of '
             f'{len(result.evaluations)} candidates',
             '(of those meeting every target, the one whose limit cycle the describing function predicts',
             "best); the compensator's estimate is F_C.",
             '', 'target | measured | required | met']
    lines += [f'{t.name} | {t.value} | {t.requirement} | {"yes" if t.met else "NO"}' for t in chosen.targets]
    return '\n'.join(lines)
