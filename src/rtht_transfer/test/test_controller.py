"""The discrete feedback controller compensator (the RTHS benchmark's sample controller)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from rtht_common.errors import ConfigError
from rtht_transfer.controller import BENCHMARK_PREFILTER, DiscreteFilter, FeedbackController, tustin

RATE = 4096.0


def test_the_pi_is_tustins_difference_equation() -> None:
    """G_C = kp + ki/s by Tustin: u[k] = u[k-1] + (kp + ki T/2) e[k] + (ki T/2 - kp) e[k-1], by hand."""
    kp, ki, period = 2.0, 95.0, 1.0 / RATE
    pi = DiscreteFilter(numerator=[kp, ki], denominator=[1.0, 0.0], rate=RATE)
    errors = np.random.default_rng(3).standard_normal(500)
    u_previous, e_previous = 0.0, 0.0
    for e in errors:
        expected = u_previous + (kp + ki * period / 2) * e + (ki * period / 2 - kp) * e_previous
        assert pi.step(float(e)) == pytest.approx(expected, rel=1e-9, abs=1e-12)
        u_previous, e_previous = expected, e


def test_the_phase_lead_matches_scipys_bilinear_transform() -> None:
    numerator, denominator = BENCHMARK_PREFILTER
    lead = DiscreteFilter(numerator=numerator, denominator=denominator, rate=RATE)
    b, a = signal.bilinear(numerator, denominator, fs=RATE)
    inputs = np.random.default_rng(5).standard_normal(800)
    expected = signal.lfilter(b, a, inputs)
    np.testing.assert_allclose([lead.step(float(u)) for u in inputs], expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('order', [1, 2, 3, 4])
def test_our_tustin_is_scipys_tf2ss_and_bilinear_cont2discrete(order: int) -> None:
    """``tustin`` (NumPy, so that the transfer node never imports scipy.signal) against scipy's own
    ``tf2ss`` + ``cont2discrete(method='bilinear')`` on random stable, proper (biproper and strictly
    proper) transfer functions; and a filter of order > 1 against ``bilinear`` + ``lfilter``."""
    rng = np.random.default_rng(order)
    for strictly in (False, True):
        poles = -rng.uniform(5.0, 900.0, order)
        denominator = 2.5 * np.poly(poles)
        numerator = rng.uniform(0.5, 3.0, order if strictly else order + 1) * 10.0 ** rng.uniform(0, 3)
        a, b, c, d = signal.tf2ss(numerator, denominator)
        expected = signal.cont2discrete((a, b, c, d), 1.0 / RATE, method='bilinear')
        ours = tustin(numerator, denominator, RATE)
        for mine, theirs in zip(ours, (expected[0], expected[1][:, 0], expected[2][0], expected[3][0, 0]), strict=True):
            np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-15 * np.max(np.abs(theirs)))
        block = DiscreteFilter(numerator=numerator.tolist(), denominator=denominator.tolist(), rate=RATE)
        z_b, z_a = signal.bilinear(numerator, denominator, fs=RATE)
        inputs = rng.standard_normal(400)
        outputs = [block.step(float(u)) for u in inputs]
        np.testing.assert_allclose(outputs, signal.lfilter(z_b, z_a, inputs), rtol=1e-7,
                                   atol=1e-9 * np.max(np.abs(outputs)))


def test_a_pure_gain_is_a_gain() -> None:
    gain = DiscreteFilter(numerator=[3.0], denominator=[2.0], rate=RATE)
    assert gain.step(4.0) == 6.0


def test_the_controller_closes_the_loop_on_the_error_and_quantises_like_its_converters() -> None:
    q = 1.0 / 2 ** 18
    controller = FeedbackController(rate=RATE, quantization=q, saturation=3.8)
    outputs = [controller.step(x_demand=1e-3 * np.sin(j / 50), v_demand=0.0, x_feedback=0.9e-3 * np.sin(j / 50))
               for j in range(400)]
    assert all(abs(u / q - round(u / q)) < 1e-6 for u in outputs)
    saturating = FeedbackController(rate=RATE, saturation=0.01)
    assert abs(saturating.step(x_demand=5.0, v_demand=0.0, x_feedback=0.0)) <= 0.01
    # Without converters, a constant error integrates: the PI's 95/s.
    plain = FeedbackController(rate=RATE, prefilter=([1.0], [1.0]))
    first = plain.step(x_demand=1.0, v_demand=0.0, x_feedback=0.0)
    later = [plain.step(x_demand=1.0, v_demand=0.0, x_feedback=0.0) for _ in range(4096)][-1]
    assert first == pytest.approx(2.0 + 95.0 / RATE / 2)
    assert later == pytest.approx(2.0 + 95.0 * 4096.5 / RATE, rel=1e-6)


@pytest.mark.parametrize(('numerator', 'denominator', 'message'), [
    ([1.0], [1.0, -2.0], 'unstable'),
    ([1.0, 0.0, 0.0], [1.0, 1.0], 'proper'),
    ([1.0], [0.0], 'non-zero leading'),
])
def test_a_bad_controller_is_one_line(numerator, denominator, message) -> None:
    with pytest.raises(ConfigError, match=message) as error:
        FeedbackController(rate=RATE, feedback=(numerator, denominator))
    assert '\n' not in str(error.value)


def test_the_lead_time_predicts_the_target_with_the_demand_velocity() -> None:
    """x_N + tau x_N' ahead of the pre-filter: with no pre-filter and a proportional G_C = 1 the command
    is that prediction minus the measurement."""
    controller = FeedbackController(rate=RATE, feedback=([1.0], [1.0]), prefilter=([1.0], [1.0]), lead_time=0.004)
    assert controller.step(x_demand=0.01, v_demand=0.5, x_feedback=0.002) == pytest.approx(0.01 + 0.004 * 0.5 - 0.002)
    with pytest.raises(ConfigError, match='lead_time'):
        FeedbackController(rate=RATE, lead_time=-1.0)
