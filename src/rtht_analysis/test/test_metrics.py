"""Figures of merit on synthetic signals with known answers (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtht_analysis import metrics
from rtht_analysis.emulated import emulated_displacement
from rtht_analysis.graph import LOOP_NODES, resolve_graph

RATE = 1000.0
T = np.arange(6000) / RATE


def test_known_delay_by_cross_correlation_sub_sample() -> None:
    reference = np.sin(2 * np.pi * 1.7 * T) + 0.3 * np.sin(2 * np.pi * 4.1 * T)
    response = np.sin(2 * np.pi * 1.7 * (T - 0.0123)) + 0.3 * np.sin(2 * np.pi * 4.1 * (T - 0.0123))
    assert metrics.tracking_delay(reference, response, RATE) == pytest.approx(0.0123, abs=5e-5)


def test_j2_j3_are_the_normalised_std_and_peak_errors() -> None:
    reference = 2.0 * np.sin(2 * np.pi * T)
    response = reference + 0.1 * np.sin(2 * np.pi * 7 * T)
    assert metrics.normalised_rms_error(reference, response) == pytest.approx(0.05, rel=1e-3)
    assert metrics.normalised_peak_error(reference, response) == pytest.approx(0.05, rel=1e-3)


def test_frequency_evaluation_index_of_a_scaled_delayed_sine() -> None:
    reference = np.sin(2 * np.pi * 2.0 * T)
    response = 0.8 * np.sin(2 * np.pi * 2.0 * (T - 0.01))
    index = metrics.frequency_evaluation_index(reference, response, RATE)
    assert index.amplitude == pytest.approx(0.8, rel=1e-6)
    assert index.phase_deg == pytest.approx(-7.2, abs=1e-6)
    assert index.delay == pytest.approx(0.01, rel=1e-6)


def test_sine_response_known_phase_and_ratio() -> None:
    reference = np.sin(2 * np.pi * 5.0 * T)
    response = 0.25 * np.sin(2 * np.pi * 5.0 * T - math.radians(35.3)) + 0.002
    ratio, lag = metrics.sine_response(reference, response, 5.0, RATE)
    assert ratio == pytest.approx(0.25, rel=1e-9) and lag == pytest.approx(35.3, abs=1e-9)


def test_limit_cycle_amplitude_is_what_remains_besides_the_drive() -> None:
    drive = 0.005 * np.sin(2 * np.pi * 0.5 * T) + 0.0004 * np.sin(2 * np.pi * 1.5 * T)  # drive + 3rd harmonic
    spurious = 0.0007 * np.sin(2 * np.pi * 9.3 * T + 0.4)
    assert metrics.limit_cycle_amplitude(drive, 0.5, RATE) == pytest.approx(0.0, abs=1e-12)
    assert metrics.limit_cycle_amplitude(drive + spurious, 0.5, RATE) == pytest.approx(0.0007, rel=0.01)


def test_step_metrics_of_a_known_second_order_response() -> None:
    zeta, omega = 0.1, 50.0
    t = np.arange(20000) / 10000.0
    sigma, omega_d = zeta * omega, omega * math.sqrt(1 - zeta ** 2)
    x = 0.01 * (1 - np.exp(-sigma * t) * (np.cos(omega_d * t) + sigma / omega_d * np.sin(omega_d * t)))
    result = metrics.step_metrics(x, 10000.0)
    assert result.overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)), rel=1e-3)
    # Brute force on the same signal: the last sample outside the 2 % band.
    outside = np.nonzero(np.abs(x - 0.01) > 0.02 * 0.01)[0]
    assert result.settling_time == pytest.approx((outside[-1] + 1) / 10000.0, abs=1e-9)
    assert 0.6 < result.settling_time < 4.0 / sigma


def test_emulated_linear_step_is_the_analytic_response() -> None:
    values = resolve_graph({'numerical': {'excitation.type': 'step', 'excitation.amplitude': 15.0},
                            'rig_sim': {'specimen.model': 'linear', 'specimen.stiffness': 2130.0}}, LOOP_NODES)
    x = emulated_displacement(values, 2000)
    stiffness, sigma = 3130.0, 5.0
    omega_d = math.sqrt(stiffness - sigma ** 2)
    t = np.arange(2000) / 1000.0
    envelope = np.exp(-sigma * t) * (np.cos(omega_d * t) + sigma / omega_d * np.sin(omega_d * t))
    analytic = 15.0 / stiffness * (1 - envelope)
    assert np.max(np.abs(x - analytic)) < 1e-9


def test_sweep_response_of_a_known_linear_system() -> None:
    """x'' + 2 zeta w x' + w^2 x = w^2 f: the estimate follows the analytic response in every band."""
    from scipy import signal

    from rtht_analysis.metrics import sweep_response

    rate, duration = 1000.0, 40.0
    t = np.arange(int(duration * rate)) / rate
    f = np.sin(2 * np.pi * (0.5 * t + (30.0 - 0.5) * t * t / (2 * duration)))
    omega, zeta = 2 * np.pi * 8.0, 0.2
    system = signal.lti([omega ** 2], [1.0, 2 * zeta * omega, omega ** 2])
    _, x, _ = signal.lsim(system, f, t)
    frequencies, response = sweep_response(f, x, rate, f_start=0.5, f_end=30.0, duration=duration, band=(1.0, 25.0))
    _, analytic = signal.freqresp(system, 2 * np.pi * frequencies)
    assert np.max(np.abs(20 * np.log10(np.abs(response / analytic)))) < 0.5
    assert np.max(np.abs(np.degrees(np.angle(response / analytic)))) < 3.0


def test_report_rows_and_discussion_follow_the_measured_figures() -> None:
    """A comparison the numbers do not support is not written (here: lag compensation that adds lag)."""
    from rtht_analysis.margins import margins_table
    from rtht_analysis.report import comparison_rows, discussion
    from rtht_bringup.report import experiments

    named = {run.name: run for run in experiments()}
    for run in named.values():
        run.result = {'outcome': 'finished', 'energy': {'peak_delta_e_J': 1.0},
                      'sine': {'limit_cycle_amplitude_m': 0.001, 'phase_lag_vs_emulated_deg': 30.0},
                      'step': {'settling_time_s': 1.0, 'emulated_settling_time_s': 0.5, 'steady_state_error_m': 0.0}}
    named['fig17_20Hz_passivity+lag'].result['sine']['phase_lag_vs_emulated_deg'] = 40.0
    named['fig16_0.1Hz_friction'].result['sine'] = {'limit_cycle_amplitude_m': 0.00075}  # a 25 % reduction
    tables = [margins_table({'rig_sim': {'actuator.model': model}}, low=1000.0, high=4000.0, points=3)
              for model in ('servo', 'tf2', 'delay')]
    from rtht_analysis.calibration import Target

    unmet = [Target("Fig. 15: G(s) identified on the 2 mm compensated sweep against the paper's", '2.50 dB, 1.00 deg',
                    '<= 2 dB and 6 deg', False)]
    rows = {(row[0], row[1]): row for row in comparison_rows(named, tables, sweeps=[], targets=unmet,
                                                             gain_match=30.0)}
    assert rows[('Fig. 15', "G(s) identified on the 2 mm compensated sweep against the paper's")][4] == 'differs'
    assert rows[('Fig. 17c', 'phase lag at 20 Hz vs emulated, passivity+lag')][4] == \
        'lag compensation does not reduce it'
    assert rows[('Fig. 16a', 'limit-cycle reduction at 0.1 Hz, friction')][4].startswith('agrees;')
    assert rows[('Fig. 16a', 'limit-cycle reduction at 0.1 Hz, passivity')][4].startswith('differs by -95 points;')
    # Lag compensation that leaves the 30 Hz lag as it was is not what the paper saw.
    fig16b = 'phase lag at 30 Hz vs emulated: uncompensated / friction / friction+lag / passivity'
    assert rows[('Fig. 16b', fig16b)][4] == 'differs'
    assert rows[('Fig. 13', 'step to 10 mm without passivity control (b = 0)')][4].startswith('agrees: the tangent')
    assert rows[('Fig. 8', '20 kN/m, 3 ms delay, b = 0')][4] == 'differs'  # it finished: not the paper's outcome
    text = '\n'.join(discussion(named, list(rows.values()), tables, quick=False, gain_match=30.0))
    assert 'removes most' not in text and 'reduces it' not in text
    assert 'passivity: ours 0 % against 95 %' in text
    assert 'b = 30: the step settles in 1 s against 0.5 s emulated (2x' in text
    assert f'{tables[1].critical / 1e3:.2f} N/mm' in text


def test_the_gain_study_marks_the_finished_gain_closest_to_the_emulated_settling() -> None:
    from rtht_analysis.report import Experiment, gain_study

    named = {}
    for gain, outcome, settling in ((0.0, 'aborted', 0.70), (10.0, 'finished', 1.2), (100.0, 'finished', 0.8),
                                    (1000.0, 'finished', 0.55)):
        named[f'fig13_step10mm_b{gain:g}'] = Experiment('', '', {}, 1.0, 1.0, result={
            'outcome': outcome, 'step': {'settling_time_s': settling, 'overshoot': 0.1,
                                         'emulated_settling_time_s': 0.7}})
        named[f'fig14_impulse_b{gain:g}'] = Experiment('', '', {}, 1.0, 1.0, result={'outcome': 'finished',
                                                                                       'rate': 1000.0},
                                                       signals={'x_P': np.full(2000, 1e-3)})
    rows, match = gain_study(named, (0.0, 10.0, 100.0, 1000.0))
    assert match == 100.0  # 0.8 s is closest to 0.7 s among finished runs (the aborted b = 0 is 0.70)
    assert [row.impulse_late_mm for row in rows] == pytest.approx([1.0] * 4)
