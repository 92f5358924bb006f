"""Rig core: actuator models, stick-slip friction, cubic specimen, interlock (no rclpy)."""

from __future__ import annotations

import math

import pytest

from rtht_common.errors import TestAborted
from rtht_common.params import resolve
from rtht_rig_sim.actuator import DelayActuator, SecondOrderActuator, ServoActuator, ServoGains
from rtht_rig_sim.config import PARAMETERS, build_core
from rtht_rig_sim.specimen import Specimen

PARAMETERS_BY_NAME = {spec.name: spec for spec in PARAMETERS}

#: These tests command steps to see the models respond; a real rig's speed and acceleration
#: interlocks (tested on their own below) would refuse them, so they are opened here.
_OPEN = {'limits.velocity': 1e6, 'limits.acceleration': 1e12}


def _rig(**overrides: object):
    return build_core(resolve(PARAMETERS, {**_OPEN, **overrides}))


def test_cubic_law_is_the_papers_in_si() -> None:
    """f_P[N] = 0.0014 x[mm]^3 + 2.13 x[mm]; k_P = 0.0042 x^2 + 2.13 N/mm."""
    cubic = Specimen(model='cubic')
    for x_mm in (-30.0, -8.0, 0.5, 10.0, 40.0):
        assert cubic.force(x_mm / 1000.0) == pytest.approx(0.0014 * x_mm ** 3 + 2.13 * x_mm, rel=1e-12)
        assert cubic.tangent_stiffness(x_mm / 1000.0) == pytest.approx((0.0042 * x_mm ** 2 + 2.13) * 1000.0)
    assert cubic.force(0.010) == pytest.approx(22.7)
    assert Specimen(model='linear', stiffness=20000.0).force(0.001) == pytest.approx(20.0)


def test_ideal_actuator_follows_the_command() -> None:
    rig = _rig(**{'actuator.model': 'ideal', 'specimen.model': 'linear'})
    reading = rig.step(0, 0.004)
    assert reading.x == 0.004 and reading.f == pytest.approx(2130.0 * 0.004)


def test_delay_of_whole_samples() -> None:
    rig = _rig(**{'actuator.model': 'delay', 'actuator.delay': 0.003})
    commands = [0.001 * (j + 1) for j in range(10)]
    readings = [rig.step(j, c).x for j, c in enumerate(commands)]
    assert readings[:3] == [0.0, 0.0, 0.0]
    assert readings[3:] == pytest.approx(commands[:-3], abs=1e-15)


def test_fractional_delay_interpolates() -> None:
    actuator = DelayActuator(delay=1.5e-4, h=1e-4)
    outputs = [actuator.step(c, 0.0, 1e-4, Specimen()) for c in (1.0, 1.0, 1.0, 1.0)]
    assert outputs == pytest.approx([0.0, 0.5, 1.0, 1.0])


def test_tf2_static_gain_and_frequency_response_are_the_papers_g_of_s() -> None:
    """G(s) = 72590/(s^2 + 223.8 s + 61660): static gain 1.177 and, at 30 Hz (near its resonant
    peak), the analytic |G(j w)| and phase, from a steady sine through the stepped model."""
    h, b0, a1, a0 = 5e-5, 72590.0, 223.8, 61660.0
    actuator = SecondOrderActuator(numerator=b0, a1=a1, a0=a0, h=h)
    x = 0.0
    for _ in range(40000):
        x = actuator.step(0.001, 0.0, h, Specimen())
    assert x == pytest.approx(0.001 * b0 / a0, rel=1e-9)
    frequency = 30.0
    omega = 2 * math.pi * frequency
    actuator = SecondOrderActuator(numerator=b0, a1=a1, a0=a0, h=h)
    samples = int(1.0 / h)
    sin_sum = cos_sum = 0.0
    for j in range(2 * samples):
        x = actuator.step(math.sin(omega * (j + 0.5) * h), 0.0, h, Specimen())
        if j >= samples:  # the second second: transients gone
            t = (j + 1) * h
            sin_sum += x * math.sin(omega * t)
            cos_sum += x * math.cos(omega * t)
    measured = complex(sin_sum, cos_sum) * 2.0 / samples
    expected = b0 / complex(a0 - omega * omega, a1 * omega)
    assert abs(measured) == pytest.approx(abs(expected), rel=2e-3)
    assert math.degrees(math.atan2(measured.imag, measured.real)) == pytest.approx(
        math.degrees(math.atan2(expected.imag, expected.real)), abs=0.2)


def _servo(coulomb: float) -> ServoActuator:
    return ServoActuator(mass=2.0, gains=ServoGains(), coulomb=coulomb, force_limit=625.0, speed_limit=4.7)


def test_servo_has_unity_static_gain_against_the_spring() -> None:
    servo, specimen = _servo(0.0), Specimen(model='cubic')
    for _ in range(40000):
        servo.step(0.010, 0.0, 5e-5, specimen)
    assert servo.x == pytest.approx(0.010, rel=1e-6)


def test_friction_sticks_while_the_drive_force_is_below_coulomb() -> None:
    """A command whose servo force stays below f_C must not move the armature at all."""
    servo, specimen = _servo(coulomb=50.0), Specimen(model='linear', stiffness=2130.0)
    for _ in range(200):  # 10 ms: the integral term has not built up 50 N yet
        servo.step(1e-5, 0.0, 5e-5, specimen)
    assert servo.x == 0.0 and servo.v == 0.0 and servo.stuck


def test_stick_slip_on_a_slow_sine_stops_at_reversals_without_chatter() -> None:
    """Stick-slip: the armature rests (v == 0 exactly) for a while at each reversal,
    then breaks away; the velocity changes sign about twice per cycle, not every step."""
    servo, specimen = _servo(coulomb=20.0), Specimen(model='cubic')
    h, frequency, amplitude = 5e-5, 1.0, 0.002
    velocities = []
    for j in range(int(3.0 / h)):
        command = amplitude * math.sin(2 * math.pi * frequency * j * h)
        servo.step(command, 0.0, h, specimen)
        velocities.append(servo.v)
    stuck_fraction = sum(v == 0.0 for v in velocities) / len(velocities)
    assert 0.005 < stuck_fraction < 0.5
    signs = [v > 0 for v in velocities if v != 0.0]
    reversals = sum(a != b for a, b in zip(signs, signs[1:], strict=False))
    assert reversals <= 4 * 3  # at most a couple per reversal over 3 cycles
    # Friction costs tracking: without it the servo follows much closer.
    free = _servo(coulomb=0.0)
    errors_free, errors_friction = [], []
    servo = _servo(coulomb=20.0)
    for j in range(int(2.0 / h)):
        command = amplitude * math.sin(2 * math.pi * frequency * j * h)
        free.step(command, 0.0, h, specimen)
        servo.step(command, 0.0, h, specimen)
        errors_free.append(abs(command - free.x))
        errors_friction.append(abs(command - servo.x))
    assert max(errors_friction) > 2 * max(errors_free)


def test_servo_force_limit() -> None:
    servo = _servo(0.0)
    servo.step(1.0, 0.0, 5e-5, Specimen())
    assert servo.drive_force == 625.0


def test_servo_armature_never_exceeds_the_speed_limit() -> None:
    """Table 1: 4.7 m/s. A far step with ample force must not drive the armature faster."""
    servo = ServoActuator(mass=2.0, gains=ServoGains(), coulomb=0.0, force_limit=1e6, speed_limit=4.7)
    peak = 0.0
    for _ in range(4000):
        servo.step(1.0, 1e5, 5e-5, Specimen(model='linear', stiffness=0.0))  # plus a large feed-forward force
        peak = max(peak, abs(servo.v))
    assert peak == pytest.approx(4.7)


def test_servo_integral_does_not_wind_up_while_the_speed_demand_is_clamped() -> None:
    """A 50 mm step at 0.3 m/s takes ~0.2 s of clamped speed demand; with the integral frozen
    meanwhile the armature arrives with a small overshoot (an integrating servo winding up over
    that time overshoots by several mm)."""
    servo = ServoActuator(mass=2.0, gains=ServoGains(), coulomb=0.0, force_limit=625.0, speed_limit=0.3)
    specimen = Specimen(model='linear', stiffness=2130.0)
    peak = 0.0
    for _ in range(int(3.0 / 5e-5)):
        servo.step(0.05, 0.0, 5e-5, specimen)
        peak = max(peak, servo.x)
    assert servo.x == pytest.approx(0.05, rel=1e-3)
    assert peak - 0.05 < 0.5e-3


def test_friction_sticks_at_a_velocity_that_is_not_exactly_zero() -> None:
    """Stick is decided by a velocity band, not by float equality: a residual 1e-9 m/s sticks."""
    servo, specimen = _servo(coulomb=50.0), Specimen(model='linear', stiffness=2130.0)
    servo.v = 1e-9
    servo.stuck = False
    servo.step(1e-6, 0.0, 5e-5, specimen)
    assert servo.stuck and servo.v == 0.0 and servo.x == 0.0


def test_interlock_aborts_beyond_the_displacement_limit() -> None:
    rig = _rig(**{'actuator.model': 'ideal', 'limits.displacement': 0.02})
    rig.step(0, 0.019)
    with pytest.raises(TestAborted, match=r'displacement limit 0.02 m exceeded at step 1: x_P = 0.021'):
        rig.step(1, 0.021)


def test_non_finite_command_never_moves_the_actuator() -> None:
    rig = _rig(**{'actuator.model': 'servo'})
    rig.step(0, 0.001)
    before = rig.actuator.x
    with pytest.raises(TestAborted, match='non-finite actuator command'):
        rig.step(1, float('nan'))
    assert rig.actuator.x == before


def test_sensors_quantise_and_add_seeded_noise() -> None:
    rig = _rig(**{'actuator.model': 'ideal', 'encoder.resolution': 1e-4, 'load_cell.noise': 0.5, 'seed': 7})
    twin = _rig(**{'actuator.model': 'ideal', 'encoder.resolution': 1e-4, 'load_cell.noise': 0.5, 'seed': 7})
    readings = [rig.step(j, 0.00123 * j) for j in range(40)]
    assert readings == [twin.step(j, 0.00123 * j) for j in range(40)]
    assert readings[1].x == pytest.approx(0.0012)
    clean = _rig(**{'actuator.model': 'ideal'})
    noise = [r.f - clean.step(j, 0.00123 * j).f for j, r in enumerate(readings)]
    assert 0.35 < (sum(n * n for n in noise) / len(noise)) ** 0.5 < 0.65  # sigma 0.5 N, 40 samples


@pytest.mark.parametrize(('limit', 'model', 'command', 'reason'), [
    ('limits.velocity', 'ideal', 0.006, r'velocity limit 4.7 m/s exceeded at step 0: 6 m/s'),
    ('limits.acceleration', 'tf2', 0.02, r'acceleration limit 542 m/s\^2 exceeded at step 0: 671.24 m/s\^2'),
])
def test_speed_and_acceleration_interlocks_of_table_1(limit: str, model: str, command: float, reason: str) -> None:
    """Ideal actuator: one loop period to ``command`` is command * rate m/s. tf2 from rest: b0 x_c = 1452
    m/s^2 at the start, falling as it moves: 671 m/s^2 over the first period."""
    values = {**_OPEN, limit: PARAMETERS_BY_NAME[limit].default, 'actuator.model': model}
    rig = build_core(resolve(PARAMETERS, values))
    with pytest.raises(TestAborted, match=reason):
        rig.step(0, command)


def test_peak_force_interlock_on_the_load_cell() -> None:
    rig = _rig(**{'actuator.model': 'ideal', 'specimen.model': 'linear', 'specimen.stiffness': 20000.0})
    x = 0.0
    with pytest.raises(TestAborted, match=r'force limit 625 N exceeded at step 62: 630 N'):
        for step in range(100):
            x += 0.0005
            rig.step(step, x)
    assert x == pytest.approx(0.0315, abs=0.0006)  # 20 N/mm: 625 N at 31.25 mm


def test_safe_state_holds_the_last_safe_position_and_ramps_the_feedforward_to_zero() -> None:
    rig = build_core(resolve(PARAMETERS, {'actuator.model': 'tf2', 'safety.ramp_time': 0.1}))  # interlocks on
    for step in range(300):
        rig.step(step, 0.002, 40.0)
    with pytest.raises(TestAborted):
        rig.step(300, 0.2, 40.0)  # a jump no armature can make: refused
    held = [rig.hold(0.001) for _ in range(200)]
    assert {command for command, _ in held} == {0.002}
    forces = [force for _, force in held]
    assert forces[0] == pytest.approx(40.0 * 0.99) and forces[49] == pytest.approx(20.0)
    assert all(a >= b for a, b in zip(forces, forces[1:], strict=False)) and forces[-1] == 0.0
    assert rig.actuator.x == pytest.approx(0.002 * 72590.0 / 61660.0, rel=1e-3)  # tf2 settles at G(0) x
