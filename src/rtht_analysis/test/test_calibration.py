"""The rig calibration (paper Fig. 7, Fig. 15, the boundary) against independent truths.

* The servo derived from a G(s) is checked on the rig core's own time-domain response
  against ``scipy.signal`` on G(s).
* The calibrated params file is checked by sweeping the rig it describes through the
  reference loop (equal to the graph sample for sample) and measuring every target.
* The friction fit is checked by recovering the known friction of the rig that recorded
  the sweeps.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy import signal

from rtht_analysis import calibration as cal
from rtht_analysis import rig_fit
from rtht_analysis.calibration_targets import flatten, load_targets
from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.reference import run_reference
from rtht_common.errors import ConfigError

CALIBRATED = Path(__file__).resolve().parents[2] / 'rtht_bringup' / 'config' / 'rig_calibrated.yaml'
TARGETS = CALIBRATED.with_name('calibration_targets.yaml')


def calibrated_config() -> dict[str, dict[str, Any]]:
    document = yaml.safe_load(CALIBRATED.read_text())
    return {node.split('/')[-1]: flatten(section['ros__parameters']) for node, section in document.items()}


def _sweep(config: dict[str, dict[str, Any]], amplitude: float, compensated: bool,
           duration: float = 50.0) -> cal.Sweep:
    run_config = {node: dict(values) for node, values in config.items()}
    for node, values in cal.sweep_config(amplitude, compensated=compensated, duration=duration).items():
        run_config.setdefault(node, {}).update(values)
    run = run_reference(run_config)
    assert run.outcome == 'finished', run.reason
    traces = run.traces
    return cal.Sweep(amplitude, compensated, 1000.0, traces['actuator_command']['x'],
                     traces['actuator_command']['force_feedforward'], traces['physical_feedback']['x'])


def test_the_servo_derived_from_a_g_of_s_responds_as_that_g_of_s() -> None:
    gains = cal.servo_from_model(cal.PAPER_MODEL, mass=2.0, specimen_stiffness=2130.0)
    run = run_reference({'numerical': {'mode': 'displacement', 'duration': 0.2, 'excitation.type': 'step',
                                       'excitation.amplitude': 0.001},
                         'rig_sim': {'actuator.model': 'servo', 'specimen.model': 'linear', **gains},
                         'passivity': {'b': 0.0}})
    command = run.traces['actuator_command']['x']
    measured = run.traces['physical_feedback']['x']
    # Command j is held over (t_(j-1), t_j] and read at t_j: the exact ZOH model, shifted by one sample.
    model = signal.cont2discrete(([cal.PAPER_MODEL.b0], [1.0, cal.PAPER_MODEL.a1, cal.PAPER_MODEL.a0]),
                                 1e-3, method='zoh')
    expected = signal.lfilter(np.ravel(model[0]), np.ravel(model[1]), np.append(command, command[-1]))[1:]
    assert np.max(np.abs(measured - expected)) < 0.01 * np.max(np.abs(expected))


def _kicked_growth(rig: dict[str, Any], stiffness: float) -> float:
    """Growth (1/s) of the frictionless loop's impulse response on a linear spring, from a run."""
    run = run_reference({'rig_sim': {**rig, 'friction.model': 'coulomb', 'friction.coulomb': 0.0,
                                     'friction.static': 0.0, 'specimen.model': 'linear',
                                     'specimen.stiffness': stiffness, 'limits.displacement': 10.0,
                                     'limits.velocity': 1e6, 'limits.acceleration': 1e9, 'limits.force': 1e9},
                         'numerical': {'excitation.type': 'impulse', 'excitation.amplitude': 10.0,
                                       'excitation.pulse_width': 0.01, 'duration': 8.0},
                         'passivity': {'b': 0.0}})
    x = np.abs(run.traces['physical_feedback']['x'])
    early, late = np.max(x[1000:2000]), np.max(x[-1000:])
    return float(np.log(late / early) / 6.0)


def test_the_params_file_servo_loses_stability_at_the_fig10_boundary_in_runs_of_the_loop() -> None:
    """Fig. 10 read as the figure: the fitted servo's frictionless loop is stable at 2 % below 2.4 N/mm and
    unstable 2 % above it, in time-domain runs of the reference loop (the independent truth of the
    boundary ``rtht margins`` prints); its response keeps the paper's G(s) static gain and natural frequency."""
    rig = calibrated_config()['rig_sim']
    assert _kicked_growth(rig, 0.98 * 2400.0) < 0.0 < _kicked_growth(rig, 1.02 * 2400.0)
    kv, kp, gain, mass = (float(rig[k]) for k in ('actuator.kv', 'actuator.kp', 'actuator.command_gain',
                                                   'actuator.mass'))
    assert (kv * kp + 2130.0) / mass == pytest.approx(cal.PAPER_MODEL.a0, rel=1e-9)
    assert gain * kv * kp / mass == pytest.approx(cal.PAPER_MODEL.b0, rel=1e-9)
    assert kv / mass < cal.PAPER_MODEL.a1  # the armature is faster where friction fades


def test_the_targets_file_names_a_typo_and_a_non_number_in_one_line() -> None:
    text = 'boundary:\n  critical_stiffnes: 2400.0\n'
    with pytest.raises(ConfigError, match=r"^t\.yaml:2: boundary\.critical_stiffnes is not a target of boundary "
                                          r"\(did you mean 'critical_stiffness'\?\)$"):
        load_targets(text, source='t.yaml')
    with pytest.raises(ConfigError, match=r"^t\.yaml:3: limit_cycle\.min_peak must be a number, got '5e-5x'$"):
        load_targets('rate: 1000\nlimit_cycle:\n  min_peak: 5e-5x\n', source='t.yaml')
    with pytest.raises(ConfigError, match=r"^t\.yaml:1: boundry is not a section .*did you mean 'boundary'"):
        load_targets('boundry: {}\n', source='t.yaml')
    assert load_targets('limit_cycle: {min_peak: 1e-4}\n', source='t.yaml').limit_cycle.min_peak == 1e-4


def test_a_boundary_no_servo_reaches_is_refused_with_the_reach() -> None:
    targets = load_targets('boundary: {critical_stiffness: 20000.0}\n', source='t.yaml')
    with pytest.raises(rig_fit.TargetsUnmet, match=r'reaches 20\.000 N/mm.*short by') as caught:
        rig_fit.servo_for_boundary(targets)
    assert [t.met for t in caught.value.targets] == [False]


@pytest.mark.calibration
def test_the_calibrated_rig_meets_every_target_of_the_reference_loop() -> None:
    """Every target of calibration_targets.yaml but the describing function's, measured afresh on the params
    file's rig through the reference loop, not read from what rtht calibrate printed."""
    targets = load_targets(TARGETS.read_text(), source=str(TARGETS))
    config = calibrated_config()
    servo, candidate = rig_fit.calibrated_candidate(config['rig_sim'])
    evaluation = rig_fit.evaluate(targets, servo, candidate, complete=True, workers=2)
    assert len(evaluation.targets) == 1 + 3 + 3 + 7 + 1
    assert evaluation.met, cal.describe_targets(evaluation.targets)
    assert config['transfer']['friction_compensation.coulomb'] == config['rig_sim']['friction.coulomb']
    # The page that quotes them quotes these.
    page = (Path(__file__).resolve().parents[3] / 'docs' / 'identification-and-calibration.md').read_text()
    for target in evaluation.targets:
        if target.name.startswith(('Fig. 7: lag falls', 'Fig. 15')):
            assert target.value.replace(' deg', '') in page.replace('°', ''), target


@pytest.mark.calibration
@pytest.mark.parametrize('scale', rig_fit.limit_cycle_scales(load_targets(TARGETS.read_text(), source=str(TARGETS))))
def test_the_describing_function_predicts_the_calibrated_rigs_limit_cycle(scale: float) -> None:
    """The last three targets, one friction level each (a test of its own: each is about 40 s of rig runs on
    two processes): the describing function's Fig. 16a limit cycle against the reference loop's run."""
    targets = load_targets(TARGETS.read_text(), source=str(TARGETS))
    servo, candidate = rig_fit.calibrated_candidate(calibrated_config()['rig_sim'])
    rig = {**targets.rig, **servo, **candidate.values()}
    run = rig_fit.limit_cycle_run(targets, rig, scale)
    [target] = rig_fit.describing_targets(targets, rig, [run], workers=2)
    assert target.met, cal.describe_targets([target])


@pytest.mark.calibration
def test_a_coulomb_rig_fails_the_fig7_target_the_compensator_cancels_it() -> None:
    """The issue's starting point: with the compensator's own Coulomb law the compensated lag
    is the same at every amplitude, so the 'markedly higher at 0.5 mm' target discriminates."""
    config = calibrated_config()
    level = float(config['rig_sim']['friction.coulomb'])  # the compensator knows it: its own law, exactly
    config['rig_sim'].update({'friction.model': 'coulomb', 'friction.coulomb': level})
    assert config['transfer']['friction_compensation.coulomb'] == level
    lags = cal.lag_table([_sweep(config, amplitude, True) for amplitude in (cal.AMPLITUDES[0], cal.AMPLITUDES[-1])])
    assert lags[(True, cal.AMPLITUDES[0])] / lags[(True, cal.AMPLITUDES[-1])] < 1.05


def test_replaying_a_sweep_through_the_rig_core_reproduces_it_exactly() -> None:
    config = calibrated_config()
    sweep = _sweep(config, 0.0005, True, duration=5.0)
    rig = resolve_graph({'rig_sim': config['rig_sim']}, LOOP_NODES)['rig_sim']
    assert np.array_equal(cal.replay(rig, sweep), sweep.position)


@pytest.mark.calibration
def test_the_friction_fit_recovers_the_friction_of_the_rig_that_recorded_the_sweeps() -> None:
    config = calibrated_config()
    shape = resolve_graph({'rig_sim': config['rig_sim']}, LOOP_NODES)['rig_sim']  # its F_S / F_C and v_S
    ratio = float(shape['friction.static']) / float(shape['friction.coulomb'])
    truth = {'friction.coulomb': 6.0, 'friction.static': 6.0 * ratio}
    config['rig_sim'].update(truth)
    config['transfer']['friction_compensation.coulomb'] = 6.0
    duration = 20.0  # the same 0.1-50 Hz sweep, faster: the fit uses what lies below 10 Hz
    sweeps = [_sweep(config, amplitude, compensated, duration=duration)
              for compensated in (False, True) for amplitude in (0.0005, 0.002)]
    fit = cal.fit_friction(sweeps, shape, duration=duration)  # the level is scanned over 0.5-50 N
    for name, value in truth.items():
        assert fit.values[name] == pytest.approx(value, rel=0.01), (name, fit.values)
    assert max(fit.residual_deg.values()) < 0.05


def test_model_error_is_zero_for_the_same_model_and_measures_a_gain_error() -> None:
    assert cal.model_error(cal.PAPER_MODEL) == pytest.approx((0.0, 0.0), abs=1e-9)
    scaled = cal.SecondOrderModel(b0=cal.PAPER_MODEL.b0 * 10 ** (1.5 / 20), a1=cal.PAPER_MODEL.a1,
                                  a0=cal.PAPER_MODEL.a0)
    assert cal.model_error(scaled) == pytest.approx((1.5, 0.0), abs=1e-9)


def test_a_g_of_s_without_a_positive_servo_is_refused() -> None:
    with pytest.raises(ValueError, match='positive gains'):
        cal.servo_from_model(cal.SecondOrderModel(b0=1.0, a1=10.0, a0=100.0), mass=2.0, specimen_stiffness=2130.0)
