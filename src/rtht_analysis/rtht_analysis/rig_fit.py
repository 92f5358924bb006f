"""Fitting the simulated rig to the paper's figures (pure; ``rtht calibrate --targets``).

The targets (:mod:`rtht_analysis.calibration_targets`) are met in two steps.

**The servo** (its three gains, Kv, Kp and the command gain g, with Ki = 0) from the
frictionless second-order response ``b0 / (s^2 + a1 s + a0)`` on the specimen's spring
(:func:`rtht_analysis.calibration.servo_from_model`). The stiffness terms ``b0`` and ``a0`` are the
identified G(s)'s (Fig. 15): friction on the armature is a force against the velocity, so at the
amplitude of the identification it shows as damping, and leaves the static gain and the natural
frequency alone. The damping ``a1`` is the one unknown: it is solved (Brent) so that the
frictionless loop's critical stiffness, from the exact sampled loop ``rtht margins`` uses, is
the Fig. 10 target. This is the chosen reading of Fig. 10 (issue "The paper's limit cycle,
decided"): the paper's printed G(s) was identified on the rig with its friction and carries some
of friction's lag; the armature is faster where friction fades.

**The friction** (its level F_C and shape F_S / F_C, v_S; the bristles held) from a grid of
candidates (the targets file's ``search``): each is run through the reference loop (equal to the
graph sample for sample) on every target: Fig. 7's eight sweeps and the Fig. 15 identification
on one of them, the Fig. 11 sweep at b = 0 and at the finishing gains, and the Fig. 16a drive at
the candidate's levels and ``1 +- friction_spread`` times them; then, for those that meet them
all, the describing function's Fig. 16a prediction (the costliest check) at the three levels.
Of the candidates that meet every target, the one whose limit cycle the describing function
predicts best (the largest room of its worst describing-function target) is kept: a limit
cycle that a first-harmonic balance predicts at each friction level is one set by friction's
amplitude-dependent lag against the loop's margin, not by how close the loop is to its linear
boundary, which is the knife edge the Fig. 16a target is about. Ties go to the most room over
all targets (the largest smallest :attr:`Target.slack`). A candidate that misses a target is
told with the target it misses and by how much; when none meets them all, :func:`fit` raises
with the closest one's shortfalls.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize

from rtht_analysis import calibration as cal
from rtht_analysis.calibration_targets import Targets
from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.identify import SecondOrderModel, identify
from rtht_analysis.metrics import _harmonic_basis
from rtht_analysis.reference import ReferenceRun, run_reference
from rtht_common.errors import ConfigError

#: The sweep of Fig. 11 (s, Hz).
SWEEP_DURATION, SWEEP_START, SWEEP_END = 50.0, 0.1, 50.0


class TargetsUnmet(Exception):
    """No rig of the search meets the targets; ``targets`` are the closest candidate's."""

    def __init__(self, message: str, targets: Sequence[cal.Target]) -> None:
        super().__init__(message)
        self.targets = list(targets)


def _rates(targets: Targets) -> dict[str, dict[str, Any]]:
    return {node: {'rate': targets.rate} for node in ('numerical', 'transfer', 'rig_sim', 'passivity')}


def graph(targets: Targets, rig: dict[str, Any], **nodes: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """A test configuration on ``rig`` at the targets' rate, ``nodes`` merged on top."""
    config = _rates(targets)
    config['rig_sim'].update(rig)
    for node, values in nodes.items():
        config.setdefault(node, {}).update(values)
    return config


def frictionless_boundary(targets: Targets, rig: dict[str, Any]) -> float | None:
    """Critical stiffness (N/m) of ``rig``'s servo without friction in the exact sampled loop (``rtht margins``)."""
    from rtht_analysis.margins import sampled_loop

    frictionless = {**rig, 'friction.model': 'coulomb', 'friction.coulomb': 0.0, 'friction.static': 0.0}
    config = graph(targets, frictionless, transfer={'compensator': 'none', 'friction_compensation.enabled': False})
    return sampled_loop(config).critical_stiffness()


def servo_for_boundary(targets: Targets) -> dict[str, float]:
    """The servo gains of the module docstring: ``a1`` solved for the Fig. 10 boundary.

    Raises :class:`TargetsUnmet` naming the boundary the servo can reach when the target lies outside it.
    """
    ident = targets.identification
    mass = float(targets.rig['actuator.mass'])
    frictionless = {**targets.rig, 'friction.model': 'coulomb', 'friction.coulomb': 0.0, 'friction.static': 0.0}
    specimen = resolve_graph({'rig_sim': frictionless}, LOOP_NODES)['rig_sim']['specimen.stiffness']

    def gains(a1: float) -> dict[str, float]:
        model = SecondOrderModel(b0=ident.numerator, a1=a1, a0=ident.a0)
        return cal.servo_from_model(model, mass=mass, specimen_stiffness=float(specimen))

    def boundary(a1: float) -> float:
        found = frictionless_boundary(targets, {**targets.rig, **gains(a1)})
        return math.inf if found is None else found

    goal = targets.boundary.critical_stiffness
    low, high = 0.25 * ident.a1, 2.0 * ident.a1  # the boundary falls as the damping grows
    top, bottom = boundary(low), boundary(high)
    if not bottom <= goal <= top:
        reach = f'{bottom / 1e3:.3f}-{top / 1e3:.3f} N/mm' if math.isfinite(top) else f'above {bottom / 1e3:.3f} N/mm'
        miss = goal - top if goal > top else bottom - goal
        target = cal.Target('Fig. 10: critical stiffness of the frictionless loop', f'reachable {reach}',
                            f'{goal / 1e3:.3f} N/mm', False, -abs(miss) / goal)
        raise TargetsUnmet(f'no servo with the identified G(s)\'s static gain and natural frequency reaches '
                           f'{goal / 1e3:.3f} N/mm: its damping a1 in {low:.4g}-{high:.4g} 1/s gives {reach} '
                           f'(short by {abs(miss) / 1e3:.3f} N/mm)', [target])
    a1 = optimize.brentq(lambda a: boundary(a) - goal, low, high, xtol=1e-6 * ident.a1)
    return gains(a1)


@dataclass(frozen=True)
class Candidate:
    """One friction law of the search: F_C (N), F_S / F_C and v_S (m/s)."""

    coulomb: float
    static_ratio: float
    stribeck_velocity: float

    def values(self, scale: float = 1.0) -> dict[str, float]:
        """The rig_sim friction levels, both scaled by ``scale``."""
        return {'friction.coulomb': scale * self.coulomb, 'friction.static': scale * self.static_ratio * self.coulomb,
                'friction.stribeck_velocity': self.stribeck_velocity}

    def describe(self) -> str:
        return (f'F_C = {self.coulomb:g} N, F_S = {self.static_ratio * self.coulomb:g} N, '
                f'v_S = {1e3 * self.stribeck_velocity:g} mm/s')


def candidates(targets: Targets) -> list[Candidate]:
    """Every combination of the search's levels and shapes."""
    search = targets.search
    return [Candidate(c, r, v) for c in search.coulomb for r in search.static_ratio for v in search.stribeck_velocity]


def sweep_configs(targets: Targets, rig: dict[str, Any]) -> list[dict[str, dict[str, Any]]]:
    """The eight Fig. 7 sweeps of ``rig`` as test configurations (the compensator knows F_C)."""
    out = []
    for compensated in (False, True):
        for amplitude in cal.AMPLITUDES:
            nodes = cal.sweep_config(amplitude, compensated=compensated)
            nodes['transfer']['friction_compensation.coulomb'] = float(rig['friction.coulomb'])
            out.append(graph(targets, rig, **nodes))
    return out


def sweeps(targets: Targets, rig: dict[str, Any], runs: Sequence[ReferenceRun] | None = None) -> list[cal.Sweep]:
    """The eight Fig. 7 sweeps of ``rig`` through the reference loop (``runs``: those of
    :func:`sweep_configs`, already run)."""
    configs = sweep_configs(targets, rig)
    if runs is None:
        runs = [run_reference(config) for config in configs]
    out = []
    for config, run in zip(configs, runs, strict=True):
        amplitude = float(config['numerical']['excitation.amplitude'])
        if run.outcome != 'finished':
            raise ConfigError(f'the {1e3 * amplitude:g} mm sweep of the rig aborted: {run.reason}')
        traces = run.traces
        out.append(cal.Sweep(amplitude, bool(config['transfer']['friction_compensation.enabled']), targets.rate,
                             traces['actuator_command']['x'], traces['actuator_command']['force_feedforward'],
                             traces['physical_feedback']['x']))
    return out


def actuator_targets(targets: Targets, rig: dict[str, Any], runs: Sequence[ReferenceRun] | None = None
                     ) -> tuple[list[cal.Target], SecondOrderModel]:
    """Fig. 7 on the eight sweeps and Fig. 15 on the identified one; the identified G(s)."""
    recorded = sweeps(targets, rig, runs)
    ident = targets.identification
    chosen = [s for s in recorded if s.compensated == ident.compensated and s.amplitude == ident.amplitude]
    if not chosen:
        raise ConfigError(f'identification.amplitude {ident.amplitude:g} m is not one of the Fig. 7 sweeps '
                          f'({", ".join(f"{a:g}" for a in cal.AMPLITUDES)} m)')
    model = identify(chosen[0].command, chosen[0].position, targets.rate).model
    paper = SecondOrderModel(b0=ident.numerator, a1=ident.a1, a0=ident.a0)
    found = cal.fig7_targets(recorded, marked_ratio=targets.actuator.marked_ratio)
    found.append(cal.model_target(model, paper, amplitude=ident.amplitude, compensated=ident.compensated,
                                  max_db=ident.max_amplitude_error_db, max_deg=ident.max_phase_error_deg))
    return found, model


def emulated_resonance(targets: Targets, rig: dict[str, Any]) -> float:
    """The emulated system's natural frequency (Hz) on the specimen's linear stiffness."""
    values = resolve_graph(graph(targets, rig), LOOP_NODES)
    numerical = values['numerical']
    return math.sqrt((float(numerical['stiffness']) + float(values['rig_sim']['specimen.stiffness']))
                     / float(numerical['mass'])) / (2.0 * math.pi)


def fig11_configs(targets: Targets, rig: dict[str, Any]) -> list[dict[str, dict[str, Any]]]:
    """The Fig. 11 sweep at b = 0, then at each finishing gain, as test configurations."""
    excitation = {'duration': SWEEP_DURATION, 'excitation.type': 'sweep',
                  'excitation.amplitude': targets.sweep.amplitude,
                  'excitation.f_start': SWEEP_START, 'excitation.f_end': SWEEP_END,
                  'excitation.sweep_duration': SWEEP_DURATION}
    return [graph(targets, rig, numerical=excitation, passivity={'b': gain})
            for gain in (0.0, *targets.sweep.finishing_gains)]


def sweep_targets(targets: Targets, rig: dict[str, Any], runs: Sequence[ReferenceRun] | None = None
                  ) -> list[cal.Target]:
    """Fig. 11: at b = 0 the sweep aborts on a limit after the resonance; it finishes at each finishing gain
    (``runs``: those of :func:`fig11_configs`, already run)."""
    if runs is None:
        runs = [run_reference(config) for config in fig11_configs(targets, rig)]
    resonance = emulated_resonance(targets, rig)
    run, *finishing = runs
    steps = run.traces['physical_feedback']['x'].size
    frequency = SWEEP_START + (SWEEP_END - SWEEP_START) * steps / (targets.rate * SWEEP_DURATION)
    on_limit = run.outcome == 'aborted' and 'limit' in (run.reason or '') and 'rig_sim' in (run.reason or '')
    value = (f'aborted at {frequency:.1f} Hz: {run.reason}' if run.outcome == 'aborted'
             else f'{run.outcome} ({run.reason or "no limit reached"})')
    found = [cal.Target('Fig. 11: the b = 0 sweep loses stability after the resonance', value,
                        f'ends on a rig limit above the emulated resonance, {resonance:.1f} Hz',
                        on_limit and frequency > resonance, (frequency / resonance - 1.0) if on_limit else -1.0)]
    for gain, run in zip(targets.sweep.finishing_gains, finishing, strict=True):
        found.append(cal.Target(f'Fig. 11: the sweep finishes at b = {gain:g}', run.outcome + (
            f': {run.reason}' if run.reason else ''), 'finished', run.outcome == 'finished',
            1.0 if run.outcome == 'finished' else -1.0))
    return found


def drive_force(targets: Targets, rig: dict[str, Any]) -> float:
    """Force amplitude (N) of the Fig. 16a drive: ``displacement`` on the emulated system, linearised."""
    values = resolve_graph(graph(targets, rig), LOOP_NODES)
    numerical = values['numerical']
    omega = 2.0 * math.pi * targets.limit_cycle.frequency
    stiffness = float(numerical['stiffness']) + float(values['rig_sim']['specimen.stiffness'])
    return targets.limit_cycle.displacement * abs(complex(stiffness - float(numerical['mass']) * omega ** 2,
                                                          float(numerical['damping']) * omega))


def limit_cycle_config(targets: Targets, rig: dict[str, Any], **nodes: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The Fig. 16a test on ``rig``: the uncompensated sine at b = 0 (``nodes`` merged on top)."""
    drive = targets.limit_cycle
    base: dict[str, dict[str, Any]] = {'numerical': {'duration': drive.duration, 'excitation.type': 'sine',
                          'excitation.frequency': drive.frequency, 'excitation.amplitude': drive_force(targets, rig)},
            'passivity': {'b': 0.0}, 'transfer': {'compensator': 'none', 'friction_compensation.enabled': False}}
    for node, values in nodes.items():
        base.setdefault(node, {}).update(values)
    return graph(targets, rig, **base)


def spurious(x: np.ndarray, frequency: float, rate: float) -> np.ndarray:
    """What is left of the second half of ``x`` after the drive and its first three harmonics."""
    half = np.asarray(x[x.size // 2:], dtype=float)
    basis = _harmonic_basis(half.size, frequency, rate, 3)
    return half - basis @ np.linalg.lstsq(basis, half, rcond=None)[0]


@dataclass(frozen=True)
class LimitCycleRun:
    """One Fig. 16a run: friction scale, outcome, amplitude (sqrt 2 RMS of the spurious part, m), its
    smallest peak over the windows (m)."""

    scale: float
    outcome: str
    amplitude: float
    smallest_peak: float


def _scaled(rig: dict[str, Any], scale: float) -> dict[str, Any]:
    """``rig`` with its friction levels times ``scale``."""
    return {**rig, 'friction.coulomb': scale * float(rig['friction.coulomb']),
            'friction.static': scale * float(rig['friction.static'])}


def limit_cycle_run(targets: Targets, rig: dict[str, Any], scale: float, run: ReferenceRun | None = None
                    ) -> LimitCycleRun:
    """The Fig. 16a drive on ``rig`` with its friction levels times ``scale`` (``run``: that test, already run)."""
    if run is None:
        run = run_reference(limit_cycle_config(targets, _scaled(rig, scale)))
    if run.outcome != 'finished':
        return LimitCycleRun(scale, run.outcome, math.nan, 0.0)
    left = spurious(run.traces['physical_feedback']['x'], targets.limit_cycle.frequency, targets.rate)
    window = max(1, round(targets.limit_cycle.window * targets.rate))
    peaks = np.max(np.abs(left[:left.size // window * window].reshape(-1, window)), axis=1)
    return LimitCycleRun(scale, 'finished', float(math.sqrt(2.0) * np.std(left)), float(np.min(peaks)))


def limit_cycle_scales(targets: Targets) -> tuple[float, float, float]:
    spread = targets.limit_cycle.friction_spread
    return (1.0 - spread, 1.0, 1.0 + spread)


def limit_cycle_targets(targets: Targets, runs: Sequence[LimitCycleRun]) -> list[cal.Target]:
    """Fig. 16a: a sustained, bounded oscillation of at least ``min_peak`` in every window, at each scale."""
    need = targets.limit_cycle.min_peak
    found = []
    for run in runs:
        value = (f'{run.outcome}' if run.outcome != 'finished' else
                 f'smallest peak {1e3 * run.smallest_peak:.3f} mm (amplitude {1e3 * run.amplitude:.3f} mm)')
        found.append(cal.Target(f'Fig. 16a: sustained oscillation, friction x {run.scale:g}', value,
                                f'finished, >= {1e3 * need:g} mm in every {targets.limit_cycle.window:g} s window '
                                'of the second half', run.outcome == 'finished' and run.smallest_peak >= need,
                                run.smallest_peak / need - 1.0 if run.outcome == 'finished' else -1.0))
    return found


def describing_targets(targets: Targets, rig: dict[str, Any], runs: Sequence[LimitCycleRun], *,
                       workers: int = 1) -> list[cal.Target]:
    """Fig. 16a: the describing function's limit cycle (x_P) within ``describing_tolerance`` of each run."""
    from rtht_analysis.describing import Drive, limit_cycle, loop_model
    from rtht_rig_sim import config as rig_config

    tolerance = targets.limit_cycle.describing_tolerance
    drive = Drive(amplitude=targets.limit_cycle.displacement, frequency=targets.limit_cycle.frequency)
    found = []
    for run in runs:
        values = resolve_graph(limit_cycle_config(targets, _scaled(rig, run.scale)), LOOP_NODES)
        cycle = limit_cycle(loop_model(values), rig_config.build_specimen(values['rig_sim']), DESCRIBING_AMPLITUDES,
                            drive=drive, drive_points=4, workers=workers)
        predicted = cycle.amplitude if cycle.verdict == 'limit cycle' else None
        error = (predicted / run.amplitude - 1.0) if predicted is not None and run.amplitude > 0 else math.inf
        value = (f'{1e3 * predicted:.3f} mm against {1e3 * run.amplitude:.3f} mm ({100 * error:+.1f} %)'
                 if predicted is not None else f'{cycle.verdict} against {1e3 * run.amplitude:.3f} mm')
        found.append(cal.Target(f'{DESCRIBING_NAME}, friction x {run.scale:g}', value,
                                f'within {100 * tolerance:g} %', abs(error) <= tolerance,
                                1.0 - abs(error) / tolerance if math.isfinite(error) else -1.0))
    return found


#: The name the describing-function targets start with.
DESCRIBING_NAME = 'Fig. 16a: describing function against the run'
#: Demand amplitudes (m) of the describing-function check: 20 um to 12 mm.
DESCRIBING_AMPLITUDES = tuple(float(a) for a in np.geomspace(2e-5, 0.012, 14))


@dataclass
class Evaluation:
    """A candidate's rig and targets (``complete``: every target was checked, not only up to a miss)."""

    candidate: Candidate
    rig: dict[str, Any]
    targets: list[cal.Target] = field(default_factory=list)
    runs: list[LimitCycleRun] = field(default_factory=list)
    identified: SecondOrderModel | None = None
    complete: bool = False

    @property
    def met(self) -> bool:
        return bool(self.targets) and all(t.met for t in self.targets)

    @property
    def describing_slack(self) -> float:
        """The room of its worst describing-function target (how well the limit cycle is predicted)."""
        return min((t.slack for t in self.targets if t.name.startswith(DESCRIBING_NAME)), default=-math.inf)

    @property
    def score(self) -> float:
        """The smallest slack of its targets (the room of the tightest; < 0: a miss)."""
        return min((t.slack for t in self.targets), default=-math.inf)


def evaluate(targets: Targets, servo: dict[str, float], candidate: Candidate, *, complete: bool = False,
             workers: int = 1) -> Evaluation:
    """Every target but the describing function's on one candidate, cheapest first; unless ``complete``,
    stop at the first check that misses. A complete evaluation runs its 14 reference runs on ``workers``
    processes (they are independent); one that stops at a miss runs them in turn."""
    rig = {**targets.rig, **servo, **candidate.values()}
    result = Evaluation(candidate=candidate, rig=rig)
    boundary = frictionless_boundary(targets, rig)
    result.targets.append(cal.boundary_target(boundary, targets.boundary.critical_stiffness,
                                              targets.boundary.tolerance))
    if complete:
        return _evaluate_all(targets, result, workers)
    result.runs = [limit_cycle_run(targets, rig, 1.0)]
    result.targets += limit_cycle_targets(targets, result.runs)
    if not result.met:
        return result
    result.runs = [limit_cycle_run(targets, rig, scale) if scale != 1.0 else result.runs[0]
                   for scale in limit_cycle_scales(targets)]
    result.targets = result.targets[:1] + limit_cycle_targets(targets, result.runs)
    for check in (sweep_targets, actuator_targets):
        if not result.met:
            return result
        found = check(targets, rig)
        if isinstance(found, tuple):
            found, result.identified = found
        result.targets += found
    result.complete = True
    return result


def _evaluate_all(targets: Targets, result: Evaluation, workers: int) -> Evaluation:
    """The rest of :func:`evaluate` on every target: all the reference runs first (the longest first, so
    that the workers end together), then each check on its runs."""
    rig, scales = result.rig, limit_cycle_scales(targets)
    groups = [[limit_cycle_config(targets, _scaled(rig, scale)) for scale in scales],
              fig11_configs(targets, rig), sweep_configs(targets, rig)]
    runs = iter(run_all([config for group in groups for config in group], workers=workers))
    limit, fig11, fig7 = ([next(runs) for _ in group] for group in groups)
    result.runs = [limit_cycle_run(targets, rig, scale, run) for scale, run in zip(scales, limit, strict=True)]
    result.targets += limit_cycle_targets(targets, result.runs)
    result.targets += sweep_targets(targets, rig, fig11)
    found, result.identified = actuator_targets(targets, rig, fig7)
    result.targets += found
    result.complete = True
    return result


def run_all(configs: Sequence[dict[str, dict[str, Any]]], *, workers: int = 1) -> list[ReferenceRun]:
    """:func:`run_reference` on each of ``configs``, on ``workers`` processes; the runs in the order given."""
    return list(_pool_map(run_reference, configs, workers))


def _pool_map(function: Callable[[Any], Any], items: Sequence[Any], workers: int) -> Iterator[Any]:
    """``function`` of each item, in order, on ``workers`` processes (in this one for one worker or one item);
    each result as it comes, so a caller can tell its progress."""
    if workers <= 1 or len(items) <= 1:
        yield from map(function, items)
        return
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=min(workers, len(items))) as executor:
        yield from executor.map(function, items)


def calibrated_candidate(rig: dict[str, Any]) -> tuple[dict[str, float], Candidate]:
    """The servo and the friction candidate of a calibrated rig's ``rig_sim`` values (a params file :func:`fit`
    wrote), as :func:`evaluate` takes them."""
    servo = {key: float(rig[key]) for key in ('actuator.kv', 'actuator.kp', 'actuator.command_gain')}
    coulomb = float(rig['friction.coulomb'])
    return servo, Candidate(coulomb, float(rig['friction.static']) / coulomb, float(rig['friction.stribeck_velocity']))


def evaluate_rig(targets: Targets, rig: dict[str, Any], *, workers: int = 1) -> Evaluation:
    """Every target, the describing function's included, measured on a calibrated rig's ``rig_sim`` values
    (a params file :func:`fit` wrote): its servo and friction law as a candidate of their own."""
    servo, candidate = calibrated_candidate(rig)
    evaluation = evaluate(targets, servo, candidate, complete=True, workers=workers)
    evaluation.targets += describing_targets(targets, evaluation.rig, evaluation.runs, workers=workers)
    return evaluation


def _evaluate_job(job: tuple[Targets, dict[str, float], Candidate]) -> Evaluation:
    return evaluate(*job)


@dataclass
class Fit:
    """What :func:`fit` found: the chosen evaluation (its targets include the describing function's) and all."""

    chosen: Evaluation
    evaluations: list[Evaluation]
    servo: dict[str, float]

    def params(self) -> dict[str, dict[str, Any]]:
        """The calibrated rig as params: the servo, the friction law, the compensator's Coulomb estimate."""
        rig = {key: value for key, value in self.chosen.rig.items() if not key.startswith('specimen.')}
        return {'rig_sim': rig, 'transfer': {'friction_compensation.coulomb': float(rig['friction.coulomb'])}}


def fit(targets: Targets, *, workers: int = 1, progress: Callable[[str], None] | None = None) -> Fit:
    """The rig of the module docstring; raises :class:`TargetsUnmet` (with the closest candidate's targets)."""
    def tell(text: str) -> None:
        if progress is not None:
            progress(text)

    tell(f'servo: the damping that puts the frictionless loop\'s boundary at '
         f'{targets.boundary.critical_stiffness / 1e3:.3f} N/mm')
    servo = servo_for_boundary(targets)
    tell('servo: ' + ', '.join(f'{key} = {value:.6g}' for key, value in servo.items()))
    pool = candidates(targets)
    jobs = [(targets, servo, candidate) for candidate in pool]
    evaluations: list[Evaluation] = []
    for index, evaluation in enumerate(_pool_map(_evaluate_job, jobs, workers), 1):
        evaluations.append(evaluation)
        tell(_progress_line(index, len(jobs), evaluation))
    passing = [e for e in evaluations if e.met]
    for evaluation in passing:
        tell(f'describing function on {evaluation.candidate.describe()}')
        evaluation.targets += describing_targets(targets, evaluation.rig, evaluation.runs, workers=workers)
        worst = min((t for t in evaluation.targets if t.name.startswith(DESCRIBING_NAME)), key=lambda t: t.slack)
        tell(f'  worst: {worst.name}: {worst.value}')
    passing = [e for e in passing if e.met]
    if passing:
        chosen = max(passing, key=lambda e: (e.describing_slack, e.score))
        return Fit(chosen=chosen, evaluations=evaluations, servo=servo)
    closest = max(evaluations, key=lambda e: (sum(t.met for t in e.targets), e.score))
    if not closest.complete:
        closest = evaluate(targets, servo, closest.candidate, complete=True, workers=workers)
    misses = [t for t in closest.targets if not t.met]
    raise TargetsUnmet(f'no candidate of the {len(pool)} meets every target; the closest, '
                       f'{closest.candidate.describe()}, misses ' + '; '.join(
                           f'{t.name} ({t.value}; needs {t.requirement})' for t in misses), closest.targets)


def _progress_line(index: int, total: int, evaluation: Evaluation) -> str:
    misses = [t for t in evaluation.targets if not t.met]
    verdict = 'meets every target checked' if not misses else f'misses {misses[0].name}: {misses[0].value}'
    return f'candidate {index} of {total}: {evaluation.candidate.describe()}: {verdict}'
