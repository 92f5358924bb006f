"""The describing-function analysis against textbook values, the exact linear loop and runs of the loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rtht_analysis import describing as df
from rtht_analysis.graph import resolve_graph
from rtht_analysis.linear import SampledLoop, servo_step
from rtht_analysis.margins import sampled_loop
from rtht_analysis.reference import run_reference
from rtht_bringup.config import load_config, shared_params
from rtht_rig_sim.specimen import Specimen


def calibrated(**rig: object) -> dict:
    config = load_config([shared_params('rig_calibrated.yaml')], [])
    return {**config['rig_sim'], **rig}


def test_relay_describing_function_is_the_textbook_value() -> None:
    """Ideal relay of level M: N(A) = 4 M / (pi A), real (Gelb and Vander Velde)."""
    for amplitude in (0.1, 1.0, 7.0):
        value = df.nonlinearity_df(lambda x: 3.0 * np.sign(x), amplitude)
        assert value.real == pytest.approx(4.0 * 3.0 / (math.pi * amplitude), rel=1e-4)
        assert abs(value.imag) < 1e-9


def test_coulomb_friction_on_a_moving_mass_is_equivalent_damping() -> None:
    """F_C sign(v) for x = A sin(w t): the first harmonic is j 4 F_C / (pi A), damping 4 F_C / (pi A w)."""
    amplitude, omega, level = 0.002, 2 * math.pi * 5.0, 10.0
    times = np.arange(20000) / 20000.0  # five whole periods
    force = level * np.sign(amplitude * omega * np.cos(omega * times))
    harmonic = df.first_harmonic(times, force, omega) / amplitude
    assert harmonic.imag == pytest.approx(4.0 * level / (math.pi * amplitude), rel=2e-3)
    assert abs(harmonic.real) < 1e-3 * abs(harmonic.imag)


@pytest.mark.parametrize(('amplitude', 'frequency'), [(0.005, 8.0), (0.01, 1.0)])
def test_servo_with_coulomb_friction_is_the_servo_with_equivalent_damping(amplitude: float, frequency: float) -> None:
    """The rig core's describing function (Coulomb friction on the servo's armature, sliding throughout)
    equals the linear servo with the textbook equivalent damping on the armature's own amplitude."""
    level = 10.0
    rig = resolve_graph({'rig_sim': calibrated(**{'friction.model': 'coulomb', 'friction.coulomb': level})})['rig_sim']
    measured = df.rig_describing_function(rig, rate=1000.0, amplitude=amplitude, frequency=frequency, stiffness=2130.0)
    omega = 2 * math.pi * frequency
    damping = 4.0 * level / (math.pi * abs(measured) * amplitude * omega)
    servo = servo_step(mass=2.0, kp=rig['actuator.kp'], ki=rig['actuator.ki'], kv=rig['actuator.kv'], h=1.0 / 20000.0,
                       command_gain=rig['actuator.command_gain'], damping=damping)
    loop = SampledLoop(actuator=servo, mass=1.0, damping=10.0, stiffness=1000.0, rate=1000.0, substeps=20)
    linear = loop.rig_response(2130.0, np.array([frequency]))[0]
    assert abs(measured / linear - 1.0) < 5e-3


def test_without_friction_the_loop_is_the_exact_sampled_loop() -> None:
    """Frictionless: L(A, w) is the linear loop's frequency response, and k_crit is its boundary."""
    config = {'rig_sim': calibrated(**{'friction.model': 'coulomb', 'friction.coulomb': 0.0, 'friction.static': 0.0})}
    model = df.loop_model(resolve_graph(config))
    frequencies = np.array([6.0, 9.0, 12.0])
    ours = model.loop(amplitude=0.001, stiffness=2130.0, drive_velocity=0.0, frequencies=frequencies)
    exact = sampled_loop(config).frequency_response(2130.0, frequencies)
    np.testing.assert_allclose(ours, exact, rtol=1e-6)
    assert df.critical_stiffness(model, 0.001) == pytest.approx(sampled_loop(config).critical_stiffness(), rel=5e-3)


def _analysis_page_row(label: str) -> str:
    """The row of docs/analysis.md's table of predictions that starts with ``label``: the page quotes
    what these tests compute."""
    page = Path(__file__).resolve().parents[3] / 'docs' / 'analysis.md'
    return next(line for line in page.read_text().splitlines() if line.startswith(f'| {label}'))


def _envelope(x: np.ndarray, rate: float, seconds: float) -> np.ndarray:
    window = round(rate * seconds)
    return np.array([np.max(np.abs(x[i:i + window])) for i in range(0, x.size - window + 1, window)])


def test_prediction_against_runs_of_the_loop() -> None:
    """The calibrated rig on a 1.6 N/mm spring, b = 0: an oscillation below the predicted threshold dies
    out, and ones started below and above the predicted limit cycle settle within 20 % of it, at its
    frequency."""
    rig = calibrated(**{'specimen.model': 'linear', 'specimen.stiffness': 1600.0})
    config = {'rig_sim': rig, 'passivity': {'b': 0.0}}
    model = df.loop_model(resolve_graph(config))
    cycle = df.limit_cycle(model, Specimen(model='linear', stiffness=1600.0), np.geomspace(5e-5, 5e-3, 11),
                           drive=None, workers=2)
    assert cycle.verdict == 'limit cycle'
    assert cycle.threshold is not None and cycle.amplitude is not None and cycle.cycle_frequency is not None
    assert cycle.threshold < cycle.amplitude
    assert (f'threshold {cycle.threshold * 1e3:.2f} mm, limit cycle {cycle.amplitude * 1e3:.2f} mm at '
            f'{cycle.cycle_frequency:.1f} Hz') in _analysis_page_row('calibrated rig on a 1.6 N/mm spring')
    for kick in (0.003, 0.015, 0.15):  # impulse areas (N s): below the threshold, below and above the cycle
        run = run_reference({**config, 'numerical': {'excitation.type': 'impulse', 'excitation.amplitude': kick / 0.01,
                                                     'excitation.pulse_width': 0.01, 'duration': 12.0}})
        assert run.outcome == 'finished'
        x = run.traces['physical_feedback']['x']
        envelope = _envelope(x, run.rate, 1.0)
        if envelope[0] < cycle.threshold:
            assert envelope[-1] < 0.05 * cycle.threshold, 'below the threshold the oscillation must die out'
            continue
        assert envelope[-1] == pytest.approx(cycle.amplitude, rel=0.2)
        tail = x[-4000:] - np.mean(x[-4000:])
        crossings = np.count_nonzero(np.diff(np.sign(tail)) > 0)
        assert crossings / 4.0 == pytest.approx(cycle.cycle_frequency, rel=0.1)


def test_cubic_specimen_describing_function() -> None:
    """First harmonic of k1 x + k3 x^3 about x0: k1 + 3 k3 x0^2 + (3/4) k3 A^2 (exact)."""
    specimen = Specimen(model='cubic')
    k1, k3 = specimen.stiffness, specimen.cubic_stiffness
    for offset, amplitude in ((0.0, 0.008), (0.005, 0.002), (-0.003, 0.01)):
        expected = k1 + 3.0 * k3 * offset ** 2 + 0.75 * k3 * amplitude ** 2
        assert df.specimen_stiffness(specimen, offset=offset, amplitude=amplitude) == pytest.approx(expected, rel=1e-9)


def _kicked(config: dict, kick: float, seconds: float) -> tuple[float, float, str]:
    """Envelope of x_P over the first and the last half second after an impulse of ``kick`` N s, and the outcome."""
    run = run_reference({**config, 'numerical': {'excitation.type': 'impulse', 'excitation.amplitude': kick / 0.01,
                                                 'excitation.pulse_width': 0.01, 'duration': seconds}})
    envelope = _envelope(run.traces['physical_feedback']['x'], run.rate, 0.5)
    return float(envelope[0]), float(envelope[-1]), run.outcome


@pytest.mark.parametrize(('rig', 'transfer'), [
    ({'actuator.model': 'tf2', 'specimen.model': 'cubic'}, {}),  # the paper's G(s)
    (None, {'friction_compensation.enabled': True}),  # the calibrated rig, compensated as the paper's tests were
], ids=['papers_g_of_s', 'calibrated_rig_compensated'])
def test_sweep_boundary_against_kicked_runs(rig: dict | None, transfer: dict) -> None:
    """b = 0 on the cubic specimen: a free oscillation about rest kicked 8 % below the predicted loss
    amplitude decays, one kicked 8 % above it grows (the Fig. 10 boundary, in runs)."""
    if rig is None:
        config = load_config([shared_params('rig_calibrated.yaml')], [])
        rig, transfer = config['rig_sim'], {**config['transfer'], **transfer}
    config = {'rig_sim': rig, 'transfer': transfer, 'passivity': {'b': 0.0}}
    model = df.loop_model(resolve_graph(config))
    # The paper's G(s) loses stability near 7 mm; the calibrated rig, whose frictionless loop is at Fig. 10's
    # 2.4 N/mm, where k1 + 3/4 k3 A^2 reaches it, near 16 mm.
    grid = (0.006, 0.008, 0.010) if rig.get('actuator.model') == 'tf2' else (0.012, 0.016, 0.020)
    boundary = df.sweep_boundary(model, Specimen(model='cubic'), grid, workers=2)
    loss = boundary.loss_amplitude
    assert loss is not None and not boundary.unstable_small
    row = ("paper's G(s) (`tf2`), cubic" if rig.get('actuator.model') == 'tf2'
           else 'calibrated rig with friction compensation, cubic')
    assert f'grows above {loss * 1e3:.2f} mm' in _analysis_page_row(row)
    omega = 2.0 * math.pi * 8.9  # the hybrid resonance: a kick of I N s starts about I / (m omega) of x_N
    for factor, grows in ((0.92, False), (1.08, True)):
        target = factor * loss
        kick = target * omega  # first guess, then corrections on the measured start (the spring is cubic)
        for _ in range(3):
            first, _, _ = _kicked(config, kick, 0.5)
            kick *= target / first
        first, last, outcome = _kicked(config, kick, 6.0)
        assert first == pytest.approx(target, rel=0.03)
        if grows:
            assert outcome == 'aborted' or last > 1.2 * first
        else:
            assert outcome == 'finished' and last < first


def test_the_frictionless_reserve_along_the_fig16a_drive_against_a_run() -> None:
    """The ceiling of issue 18's Fig. 16a target: the calibrated servo without friction, b = 0, driven
    at 0.1 Hz and 5 mm on the cubic specimen. The drive-averaged growth rate the analysis predicts for a
    small oscillation at the hybrid resonance is the decay rate of the start-up transient in a run of the
    loop (what is left of x_P once the drive and its harmonics are removed), within 25 %. It is about
    -0.45 /s, the margin of a loop calibrated to Fig. 10's 2.4 N/mm driven between 2.13 and 2.24 N/mm:
    what friction's lag must take for a limit cycle to be sustained."""
    rig = calibrated(**{'friction.model': 'coulomb', 'friction.coulomb': 0.0, 'friction.static': 0.0})
    config = {'rig_sim': rig, 'passivity': {'b': 0.0}}
    model = df.loop_model(resolve_graph(config))
    cycle = df.limit_cycle(model, Specimen(model='cubic'), (1e-4,), drive=df.FIG16A_DRIVE, workers=2)
    predicted = float(cycle.growth[0])
    assert -0.6 < predicted < -0.3
    drive = df.FIG16A_DRIVE
    omega = 2.0 * math.pi * drive.frequency
    force = drive.amplitude * abs(complex(1000.0 + 2130.0 - omega ** 2, 10.0 * omega))  # 5 mm on the emulated system
    run = run_reference({**config, 'numerical': {'excitation.type': 'sine', 'excitation.frequency': drive.frequency,
                                                 'excitation.amplitude': force, 'duration': 20.0}})
    assert run.outcome == 'finished'
    x = run.traces['physical_feedback']['x']
    t = np.arange(x.size) / run.rate
    basis = np.column_stack([np.ones_like(t)] + [f(2.0 * math.pi * n * drive.frequency * t)
                                                 for n in range(1, 6) for f in (np.sin, np.cos)])
    spurious = x - basis @ np.linalg.lstsq(basis, x, rcond=None)[0]
    # The start-up transient over 1-6 s, a whole period of the specimen's stiffness along the drive (x_0^2
    # repeats every 5 s), while it stands well above what the drive forces (a few tenths of a micrometre).
    envelope = _envelope(spurious, run.rate, 1.0)
    measured = math.log(envelope[6] / envelope[1]) / 5.0
    assert measured == pytest.approx(predicted, rel=0.25)
