"""Energy observer and passivity law (paper section 2.1), no rclpy."""

from __future__ import annotations

import math

import pytest

from rtht_common.errors import ConfigError, NonFiniteError
from rtht_passivity.observer import EnergyObserver, PassivityController, damper_rate


def test_damper_law_switches_off_for_non_positive_energy() -> None:
    assert damper_rate(0.5, 2.0) == 1.0
    assert damper_rate(0.0, 2.0) == 0.0
    assert damper_rate(-3.0, 2.0) == 0.0
    assert damper_rate(0.5, 0.0) == 0.0


def test_spring_work_is_exact_along_the_sampled_path() -> None:
    """e_P on a linear spring equals 1/2 k x^2 at every sample (trapezoidal force x backward difference)."""
    observer = EnergyObserver(rate=1000.0)
    k = 2130.0
    for j in range(500):
        x = 0.01 * math.sin(2 * math.pi * 3.0 * j / 1000.0)
        sample = observer.update(x_physical=x, f_physical=k * x, v_numerical=0.0, f_damper=0.0)
        assert sample.e_physical == pytest.approx(0.5 * k * x * x, abs=1e-12)


def test_a_lagging_actuator_shows_positive_delta_e() -> None:
    """x_P = x_N delayed: the spring receives more energy than the numerical side gave."""
    rate, k, delay = 1000.0, 2130.0, 3
    observer = EnergyObserver(rate=rate)
    omega = 2 * math.pi * 5.0
    for j in range(2000):
        t = j / rate
        v_n = 0.005 * omega * math.cos(omega * t)
        x_p = 0.005 * math.sin(omega * (t - delay / rate))
        sample = observer.update(x_physical=x_p, f_physical=k * x_p, v_numerical=v_n, f_damper=0.0)
    # Mean injected power of a delayed spring: 1/2 k A^2 omega sin(omega tau) per second.
    expected = 0.5 * k * 0.005 ** 2 * omega * math.sin(omega * delay / rate) * 2.0
    assert sample.delta_e == pytest.approx(expected, rel=0.05)


def test_the_damper_work_is_charged_to_the_numerical_side() -> None:
    """With 1 J injected and the numerical mass at 0.1 m/s, the damper c_D = b delta_e drains it.

    Independent truth: d(delta_e)/dt = -c_D v^2 = -b v^2 delta_e, so delta_e(t) = exp(-b v^2 t);
    a damper work off by any factor misses it.
    """
    gain, speed, rate = 10.0, 0.1, 1000.0
    controller = PassivityController(rate=rate, gain=gain)
    controller.observer.e_physical = 1.0  # pretend the actuator injected 1 J
    sample, damper = controller.update(x_physical=0.0, f_physical=0.0, v_numerical=speed, f_damper=0.0)
    assert damper == pytest.approx(gain * 1.0)
    steps = 1000
    for _ in range(steps):
        sample, damper = controller.update(x_physical=0.0, f_physical=0.0, v_numerical=speed,
                                           f_damper=damper * speed)
    assert sample.delta_e == pytest.approx(math.exp(-gain * speed ** 2 * steps / rate), rel=1e-4)
    assert damper == pytest.approx(gain * sample.delta_e)


def test_a_velocity_filter_does_not_book_energy_on_an_ideal_actuator() -> None:
    """Ideal actuator (x_P = x_N), 5 Hz, 5 mm on 2.13 N/mm, 2 s, 50 Hz velocity cut-off: |delta_e| < 1 % of e_P.

    The work integral uses the encoder increments, so a lagging filtered velocity cannot
    enter it (it did: about 0.14 J, what a real 3 ms delay gives).
    """
    rate, k, amplitude = 1000.0, 2130.0, 0.005
    omega = 2 * math.pi * 5.0
    observer = EnergyObserver(rate=rate, velocity_cutoff=50.0)
    peak_e_p, worst = 0.0, 0.0
    for j in range(2000):
        t = j / rate
        x = amplitude * math.sin(omega * t)
        sample = observer.update(x_physical=x, f_physical=k * x, v_numerical=amplitude * omega * math.cos(omega * t),
                                 f_damper=0.0)
        peak_e_p = max(peak_e_p, sample.e_physical)
        worst = max(worst, abs(sample.delta_e))
    assert peak_e_p == pytest.approx(0.5 * k * amplitude ** 2, rel=1e-3)
    assert worst < 0.01 * peak_e_p


def test_gain_changes_take_effect_at_the_next_update_and_disable_keeps_observing() -> None:
    controller = PassivityController(rate=1000.0, gain=1.0)
    controller.observer.e_physical = 2.0
    assert controller.update(x_physical=0.0, f_physical=0.0, v_numerical=0.0, f_damper=0.0)[1] == 2.0
    controller.set_gain(25.0)
    assert controller.update(x_physical=0.0, f_physical=0.0, v_numerical=0.0, f_damper=0.0)[1] == 50.0
    controller.enabled = False
    sample, rate = controller.update(x_physical=0.0, f_physical=0.0, v_numerical=0.0, f_damper=0.0)
    assert rate == 0.0 and sample.delta_e == 2.0 and controller.gain_in_force == 0.0


@pytest.mark.parametrize('gain', [-1.0, float('nan'), float('inf')])
def test_bad_gains_are_rejected(gain: float) -> None:
    controller = PassivityController(rate=1000.0, gain=1.0)
    with pytest.raises(ConfigError, match='b must be finite and >= 0'):
        controller.set_gain(gain)
    assert controller.gain == 1.0


def test_non_finite_samples_are_refused() -> None:
    observer = EnergyObserver(rate=1000.0)
    with pytest.raises(NonFiniteError, match='f_P'):
        observer.update(x_physical=0.0, f_physical=float('nan'), v_numerical=0.0, f_damper=0.0)


def test_velocity_filter_smooths_a_quantised_encoder() -> None:
    raw, filtered = EnergyObserver(rate=1000.0), EnergyObserver(rate=1000.0, velocity_cutoff=50.0)
    worst_raw = worst_filtered = 0.0
    for j in range(1000):
        t = j / 1000.0
        x = round(0.01 * math.sin(2 * math.pi * t) / 1e-5) * 1e-5
        true_v = 0.01 * 2 * math.pi * math.cos(2 * math.pi * t)
        a = raw.update(x_physical=x, f_physical=0.0, v_numerical=0.0, f_damper=0.0)
        b = filtered.update(x_physical=x, f_physical=0.0, v_numerical=0.0, f_damper=0.0)
        if j > 100:
            worst_raw = max(worst_raw, abs(a.velocity_physical - true_v))
            worst_filtered = max(worst_filtered, abs(b.velocity_physical - true_v))
    assert worst_filtered < worst_raw


def test_hybrid_test_limits_on_delta_e_and_the_damper_abort() -> None:
    from rtht_common.errors import TestAborted
    from rtht_passivity.observer import PassivityController

    energetic = PassivityController(rate=1000.0, gain=1.0, delta_e_limit=0.5)
    with pytest.raises(TestAborted, match=r'energy limit: delta_e = 0\.6 J exceeds limits.delta_e 0\.5 J'):
        energetic.update(x_physical=0.0, f_physical=0.0, v_numerical=0.0, f_damper=0.0)
        energetic.update(x_physical=0.01, f_physical=120.0, v_numerical=0.0, f_damper=0.0)  # 0.5*120*0.01
    damped = PassivityController(rate=1000.0, gain=1000.0, damper_rate_limit=100.0)
    damped.update(x_physical=0.0, f_physical=0.0, v_numerical=0.0, f_damper=0.0)
    with pytest.raises(TestAborted, match=r'damper limit: c_D = 600 N s/m exceeds limits.damper_rate 100 N s/m'):
        damped.update(x_physical=0.01, f_physical=120.0, v_numerical=0.0, f_damper=0.0)
