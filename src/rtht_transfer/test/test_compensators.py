"""Compensator cores (paper sections 2.2, 2.3): coefficients, exactness, convergence, bumpless switching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from rtht_common.errors import ConfigError
from rtht_common.params import resolve
from rtht_rig_sim.config import PARAMETERS as RIG_PARAMETERS
from rtht_rig_sim.config import build_core as build_rig
from rtht_transfer.adaptive import TIME_SCALE, AdaptiveCompensator
from rtht_transfer.compensator import TransferSystem
from rtht_transfer.config import PARAMETERS, apply_changes, build_core
from rtht_transfer.friction import FrictionCompensator
from rtht_transfer.inverse_model import design_inverse
from rtht_transfer.polynomial import PolynomialCompensator, extrapolation_weights


def test_inverse_model_reproduces_the_papers_coefficients_at_10_khz() -> None:
    """G^-1(z) = (76.2 z^2 - 150.7 z + 74.52) / (z^2 - 1.747 z + 0.8015), paper section 2.3."""
    b, a = design_inverse(numerator=[72590.0], denominator=[1.0, 223.8, 61660.0], pole_factor=10.0, rate=10000.0)
    assert (round(b[0], 1), round(b[1], 1), round(b[2], 2)) == (76.2, -150.7, 74.52)
    assert (round(a[0], 3), round(a[1], 3), round(a[2], 4)) == (1.0, -1.747, 0.8015)
    gain = 100 * 61660.0 / 72590.0
    b_ref, a_ref = signal.bilinear([gain, gain * 223.8, gain * 61660.0], [1.0, 2238.0, 6166000.0], fs=10000.0)
    assert np.allclose(b, b_ref) and np.allclose(a, a_ref)


def test_inverse_model_times_the_model_has_unity_static_gain() -> None:
    b, a = design_inverse(numerator=[72590.0], denominator=[1.0, 223.8, 61660.0], pole_factor=10.0, rate=1000.0)
    assert sum(b) / sum(a) * 72590.0 / 61660.0 == pytest.approx(1.0)


@pytest.mark.parametrize('numerator, denominator', [([0.0], [1.0, 1.0, 1.0]), ([1.0], [1.0, -1.0, 1.0]),
                                                    ([1.0, 2.0], [1.0, 1.0, 1.0]), ([1.0], [1.0, 1.0])])
def test_inverse_model_rejects_models_it_cannot_invert(numerator: list[float], denominator: list[float]) -> None:
    with pytest.raises(ConfigError):
        design_inverse(numerator=numerator, denominator=denominator, pole_factor=10.0, rate=1000.0)


def test_polynomial_weights_are_horiuchis_for_one_sample() -> None:
    assert extrapolation_weights(1, 1e-3, 1e-3) == pytest.approx([2.0, -1.0])
    assert extrapolation_weights(2, 1e-3, 1e-3) == pytest.approx([3.0, -3.0, 1.0])
    assert extrapolation_weights(3, 1e-3, 1e-3) == pytest.approx([4.0, -6.0, 4.0, -1.0])


@pytest.mark.parametrize('order', [1, 2, 3])
def test_polynomial_extrapolation_is_exact_for_polynomials_of_its_order(order: int) -> None:
    """Fractional delays too (Wallace et al.): 2.5 samples ahead."""
    rate, delay = 1000.0, 0.0025
    compensator = PolynomialCompensator(order=order, delay=delay, rate=rate)
    coefficients = [0.001, 0.02, -0.3, 4.0][:order + 1]

    def x(t: float) -> float:
        return sum(c * t ** n for n, c in enumerate(coefficients))

    for j in range(20):
        t = j / rate
        predicted = compensator.step(x_demand=x(t), v_demand=0.0, x_feedback=None)
    assert predicted == pytest.approx(x(19 / rate + delay), abs=1e-15)


def _drive(transfer: TransferSystem, rig_values: dict, demand, steps: int, rate: float = 1000.0):
    rig = build_rig(resolve(RIG_PARAMETERS, {'rate': rate, **rig_values}))
    feedback = None
    demands, responses, commands = [], [], []
    for j in range(steps):
        x_d, v_d = demand(j / rate)
        command = transfer.step(step=j, x_demand=x_d, v_demand=v_d, x_feedback=feedback)
        feedback = rig.step(j, command.x, command.force_feedforward).x
        demands.append(x_d)
        responses.append(feedback)
        commands.append(command.x)
    return np.array(demands), np.array(responses), np.array(commands)


def _multisine(t: float) -> tuple[float, float]:
    x = 0.002 * math.sin(2 * math.pi * 1.3 * t) + 0.001 * math.sin(2 * math.pi * 7.1 * t)
    v = 0.002 * 2 * math.pi * 1.3 * math.cos(2 * math.pi * 1.3 * t) + 0.001 * 2 * math.pi * 7.1 * math.cos(
        2 * math.pi * 7.1 * t)
    return x, v


def test_adaptive_compensator_converges_on_a_delay_and_removes_most_of_the_lag() -> None:
    rig = {'actuator.model': 'delay', 'actuator.delay': 0.003, 'specimen.model': 'linear'}
    plain = TransferSystem(rate=1000.0)
    x_d, x_p, _ = _drive(plain, rig, _multisine, 10000)
    adaptive = AdaptiveCompensator(rate=1000.0, forgetting=0.999)
    compensated = TransferSystem(rate=1000.0, compensators={'adaptive': adaptive}, selected='adaptive')
    x_d2, x_p2, _ = _drive(compensated, rig, _multisine, 10000)
    # Converged to the Taylor predictor of a 3 ms delay: theta ~ (1, tau/T, tau^2/(2 T^2)).
    assert adaptive.theta[0] == pytest.approx(1.0, abs=0.02)
    assert adaptive.theta[1] == pytest.approx(0.003 / TIME_SCALE, rel=0.1)
    error_plain = np.sqrt(np.mean((x_p[-3000:] - x_d[-3000:]) ** 2))
    error_adaptive = np.sqrt(np.mean((x_p2[-3000:] - x_d2[-3000:]) ** 2))
    assert error_adaptive < 0.1 * error_plain


def test_inverse_model_removes_most_of_the_tf2_phase_lag_at_20_hz() -> None:
    def sine(t: float) -> tuple[float, float]:
        omega = 2 * math.pi * 20.0
        return 0.001 * math.sin(omega * t), 0.001 * omega * math.cos(omega * t)

    values = resolve(PARAMETERS, {'rate': 10000.0})
    plain = build_core(values)
    lagging = _drive(plain, {'actuator.model': 'tf2'}, sine, 5000, rate=10000.0)
    compensated = build_core(resolve(PARAMETERS, {'rate': 10000.0, 'compensator': 'inverse_model'}))
    leading = _drive(compensated, {'actuator.model': 'tf2'}, sine, 5000, rate=10000.0)

    def phase_lag(demand: np.ndarray, response: np.ndarray) -> float:
        return _phase_lag(demand[2500:], response[2500:], 20.0, 10000.0)

    assert phase_lag(*lagging[:2]) > 30.0
    assert abs(phase_lag(*leading[:2])) < 0.2 * phase_lag(*lagging[:2])


def test_switching_compensators_at_run_time_is_bumpless() -> None:
    values = resolve(PARAMETERS, {'polynomial.delay': 0.01})
    transfer = build_core(values)

    def sine(t: float) -> tuple[float, float]:
        return 0.005 * math.sin(2 * math.pi * 2.0 * t), 0.005 * 2 * math.pi * 2.0 * math.cos(2 * math.pi * 2.0 * t)

    commands = []
    for j in range(2000):
        if j == 700:
            transfer.select('polynomial')  # leads by 10 ms: ~0.6 mm from the pass-through at 2 Hz
        if j == 1400:
            apply_changes(transfer, {**values, 'polynomial.delay': 0.02}, {'polynomial.delay': 0.02})
        commands.append(transfer.step(step=j, x_demand=sine(j / 1000.0)[0], v_demand=sine(j / 1000.0)[1]).x)
    increments = np.abs(np.diff(commands))
    normal = increments[:690].max()
    assert increments[695:710].max() < 1.2 * normal
    assert increments[1395:1410].max() < 1.2 * normal
    # The hand-over completes: long after the switch the command is the polynomial's.
    assert commands[1300] == pytest.approx(0.005 * math.sin(2 * math.pi * 2.0 * 1.31), abs=2e-5)


def test_friction_compensation_force_and_threshold() -> None:
    friction = FrictionCompensator(rate=1000.0, coulomb=12.0, velocity_threshold=0.002)
    assert friction.step(v_demand=0.0, x_feedback=0.0) == 0.0
    assert friction.step(v_demand=0.001, x_feedback=0.0) == pytest.approx(6.0)  # ramp on the demand at rest
    assert friction.step(v_demand=0.0, x_feedback=0.00001) == pytest.approx(12.0)  # measured 0.01 m/s
    assert friction.step(v_demand=-1.0, x_feedback=0.00002) == pytest.approx(12.0)  # measured beats demand
    assert friction.step(v_demand=1.0, x_feedback=0.0) == pytest.approx(-12.0)


def _phase_lag(demand: np.ndarray, response: np.ndarray, frequency: float, rate: float) -> float:
    """Phase lag (deg) of ``response`` behind ``demand`` at ``frequency``, by least-squares sine fit."""
    t = np.arange(demand.size) / rate
    basis = np.column_stack([np.sin(2 * np.pi * frequency * t), np.cos(2 * np.pi * frequency * t)])
    a = np.linalg.lstsq(basis, demand, rcond=None)[0]
    b = np.linalg.lstsq(basis, response, rcond=None)[0]
    return math.degrees(math.atan2(a[1], a[0]) - math.atan2(b[1], b[0]))


def test_friction_compensation_reduces_the_low_amplitude_phase_lag_of_the_servo() -> None:
    """Paper Fig. 7: at 0.5 mm friction makes the actuator lag; the feed-forward removes most of it."""
    def slow(t: float) -> tuple[float, float]:
        omega = 2 * math.pi * 5.0
        return 0.0005 * math.sin(omega * t), 0.0005 * omega * math.cos(omega * t)

    rig = {'actuator.model': 'servo', 'friction.coulomb': 20.0}
    plain = _drive(build_core(resolve(PARAMETERS, {})), rig, slow, 4000)
    compensated = _drive(build_core(resolve(PARAMETERS, {'friction_compensation.enabled': True,
                                                         'friction_compensation.coulomb': 20.0})), rig, slow, 4000)
    lag_plain = _phase_lag(plain[0][2000:], plain[1][2000:], 5.0, 1000.0)
    lag_compensated = _phase_lag(compensated[0][2000:], compensated[1][2000:], 5.0, 1000.0)
    assert lag_plain > 8.0
    assert lag_compensated < 0.3 * lag_plain


def test_adaptive_compensator_skips_a_reading_too_large_to_learn_from() -> None:
    """Found by the property test: feedback of 2e47 m overflows the recursive least-squares update (its
    denominator went to zero). The update is skipped, the estimate and the covariance stay finite, and the
    compensator goes on learning from the readings after it."""
    adaptive = AdaptiveCompensator(rate=1000.0, forgetting=0.999)
    for feedback in (None, None, None, None, None, 0.5, 0.0, 2.1928759091712466e47, 0.0, 18123738598751.0, 0.0):
        adaptive.step(x_demand=0.0, v_demand=0.0, x_feedback=feedback)
        adaptive.record_command(0.0)
    assert all(math.isfinite(v) for v in adaptive.theta)
    assert all(math.isfinite(v) for row in adaptive._p for v in row)  # noqa: SLF001
    learned = adaptive.updates
    for j in range(50):
        x = 1e-3 * math.sin(0.2 * j)
        adaptive.step(x_demand=x, v_demand=0.0, x_feedback=x)
        adaptive.record_command(x)
    assert adaptive.updates > learned
