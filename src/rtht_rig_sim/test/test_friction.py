"""Friction laws beyond Coulomb: LuGre against a fine reference, Stribeck's break-away, pre-sliding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from rtht_common.errors import ConfigError
from rtht_common.params import resolve
from rtht_rig_sim.actuator import ServoActuator, ServoGains
from rtht_rig_sim.config import PARAMETERS, build_core
from rtht_rig_sim.friction import LuGre, Stribeck, stribeck_level
from rtht_rig_sim.specimen import Specimen

LUGRE = {'coulomb': 5.0, 'static': 8.0, 'stribeck_velocity': 0.005, 'viscous': 20.0,
         'bristle_stiffness': 1e5, 'bristle_damping': 300.0}


def test_lugre_bristle_integration_agrees_with_a_stiff_ode_solver() -> None:
    """Prescribed v(t) = 0.02 cos(4 pi t): the bristle state and force at 10 kHz against Radau at 1e-11."""
    def velocity(t: float) -> float:
        return 0.02 * math.cos(4.0 * math.pi * t)

    def bristle(t: float, z: np.ndarray) -> list[float]:
        v = velocity(t)
        return [v - 1e5 * abs(v) * z[0] / stribeck_level(v, 5.0, 8.0, 0.005)]

    h, steps = 1e-4, 5000
    times = np.arange(1, steps + 1) * h
    truth = solve_ivp(bristle, (0.0, times[-1]), [0.0], method='Radau', t_eval=times, rtol=1e-11, atol=1e-14,
                      max_step=h / 4).y[0]
    friction = LuGre(**LUGRE)
    z, force = [], []
    for k in range(steps):
        v = velocity((k + 0.5) * h)  # held over the step at its mid-point
        force.append(friction.step(v, h))
        z.append(friction.z)
    z_truth_force = 1e5 * truth + 20.0 * np.array([velocity(t) for t in times])
    assert np.max(np.abs(np.array(z) - truth)) < 0.01 * 8.0 / 1e5  # 1 % of the break-away deflection
    model_force = 1e5 * np.array(z) + 20.0 * np.array([velocity(t) for t in times])
    assert np.max(np.abs(model_force - z_truth_force)) < 0.08  # N, of an 8 N break-away
    assert 5.0 < max(abs(f) for f in force) < 8.0 + 20 * 0.02  # above Coulomb near reversals, below the static


def test_lugre_servo_converges_as_the_internal_step_shrinks() -> None:
    """The whole armature with LuGre friction at 10 kHz against 100 kHz: the same motion (stable, accurate)."""
    def run(internal_rate: float) -> np.ndarray:
        rig = build_core(resolve(PARAMETERS, {'actuator.model': 'servo', 'friction.model': 'lugre',
                                              'friction.coulomb': 5.0, 'friction.static': 8.0,
                                              'friction.viscous': 20.0, 'internal_rate': internal_rate}))
        return np.array([rig.step(j, 0.0005 * math.sin(2 * math.pi * j / 1000.0)).x for j in range(1000)])

    coarse, fine = run(10000.0), run(100000.0)
    assert np.max(np.abs(coarse - fine)) < 0.02 * 0.0005


def test_lugre_pre_sliding_is_elastic_below_breakaway_and_slides_above() -> None:
    actuator = ServoActuator(mass=2.0, gains=ServoGains(kp=0.0, ki=0.0, kv=0.0), coulomb=5.0, force_limit=625.0,
                             speed_limit=4.7, friction=LuGre(**LUGRE))
    free = Specimen(model='linear', stiffness=1e-6)
    for _ in range(5000):  # 0.5 s at 10 kHz, 2.5 N: half the Coulomb level
        actuator.step(0.0, 2.5, 1e-4, free)
    loaded = actuator.x
    # Pre-sliding: micrometres (the bristle deflection F / sigma_0 = 25 um plus LuGre's small creep), at rest.
    assert 2.5 / 1e5 <= loaded < 2 * 2.5 / 1e5 and abs(actuator.v) < 1e-6
    for _ in range(5000):
        actuator.step(0.0, 0.0, 1e-4, free)
    # Released: the elastic part springs back, the creep stays (the hysteresis of pre-sliding).
    assert 0.0 < actuator.x < loaded - 0.5 * 2.5 / 1e5
    for _ in range(5000):  # 12 N > F_S: it slides
        actuator.step(0.0, 12.0, 1e-4, free)
    assert actuator.x > 0.01


@pytest.mark.parametrize(('force', 'moves'), [(7.5, False), (8.5, True)])
def test_stribeck_breaks_away_at_the_static_level_not_the_coulomb_one(force: float, moves: bool) -> None:
    actuator = ServoActuator(mass=2.0, gains=ServoGains(kp=0.0, ki=0.0, kv=0.0), coulomb=5.0, force_limit=625.0,
                             speed_limit=4.7,
                             friction=Stribeck(coulomb=5.0, static=8.0, stribeck_velocity=0.005, viscous=0.0))
    free = Specimen(model='linear', stiffness=1e-6)
    for _ in range(2000):
        actuator.step(0.0, force, 1e-4, free)
    assert (actuator.x > 1e-4) is moves
    if moves:  # sliding fast, friction has dropped to F_C: acceleration (8.5 - 5) / 2
        v0 = actuator.v
        actuator.step(0.0, force, 1e-4, free)
        assert (actuator.v - v0) / 1e-4 == pytest.approx((8.5 - 5.0) / 2.0, rel=0.01)


def test_coulomb_is_the_default_and_unchanged() -> None:
    values = {'actuator.model': 'servo', 'friction.coulomb': 3.0}
    default = build_core(resolve(PARAMETERS, values))
    explicit = build_core(resolve(PARAMETERS, {**values, 'friction.model': 'coulomb', 'friction.static': 9.0}))
    for j in range(500):
        command = 0.002 * math.sin(2 * math.pi * j / 500.0)
        assert default.step(j, command) == explicit.step(j, command)


def test_bad_friction_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match='friction.static'):
        Stribeck(coulomb=5.0, static=4.0, stribeck_velocity=0.01, viscous=0.0)
    with pytest.raises(ConfigError, match='lugre needs friction.coulomb > 0'):
        build_core(resolve(PARAMETERS, {'actuator.model': 'servo', 'friction.model': 'lugre'}))


def _servo(friction: LuGre | Stribeck | None, *, ki: float, force_limit: float, speed_limit: float) -> ServoActuator:
    return ServoActuator(mass=2.0, gains=ServoGains(kp=255.0, ki=ki, kv=572.0), coulomb=5.0,
                         force_limit=force_limit, speed_limit=speed_limit, friction=friction, command_gain=1.07)


@settings(max_examples=60, deadline=None)
@given(commands=st.lists(st.tuples(st.floats(-0.02, 0.02), st.floats(-50.0, 50.0)), min_size=1, max_size=40),
       substeps=st.integers(1, 25), ki=st.sampled_from([0.0, 11000.0]), force_limit=st.sampled_from([40.0, 625.0]),
       speed_limit=st.sampled_from([0.05, 4.7]), law=st.sampled_from(['lugre', 'stribeck', 'coulomb']),
       cubic=st.booleans())
def test_advance_equals_step_called_once_a_substep_bit_for_bit(
        commands: list[tuple[float, float]], substeps: int, ki: float, force_limit: float, speed_limit: float,
        law: str, cubic: bool) -> None:
    """:meth:`ServoActuator.advance` (the rig's loop over a held command, written out for LuGre) gives the
    same position, velocity, integral, bristle state and drive force as :meth:`step`, to the last bit, with
    the speed clamp, the force limit and the integral's anti-windup in play."""
    def law_of() -> LuGre | Stribeck | None:
        if law == 'lugre':
            return LuGre(**{**LUGRE, 'bristle_stiffness': 1e6, 'bristle_damping': 1414.2})
        return Stribeck(coulomb=5.0, static=8.0, stribeck_velocity=0.005, viscous=0.0) if law == 'stribeck' else None

    specimen = Specimen(model='cubic') if cubic else Specimen(model='linear', stiffness=2130.0)
    stepped, advanced = (_servo(law_of(), ki=ki, force_limit=force_limit, speed_limit=speed_limit)
                         for _ in range(2))
    h = 1e-3 / substeps
    for command, feedforward in commands:
        for _ in range(substeps):
            x = stepped.step(command, feedforward, h, specimen)
        assert advanced.advance(command, feedforward, h, substeps, specimen) == x
        state = (stepped.x, stepped.v, stepped._integral, stepped.drive_force, stepped.stuck)
        assert (advanced.x, advanced.v, advanced._integral, advanced.drive_force, advanced.stuck) == state
        if isinstance(stepped.friction, LuGre):
            assert isinstance(advanced.friction, LuGre) and advanced.friction.z == stepped.friction.z
