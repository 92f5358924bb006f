"""Numerical substructure core: analytic response, excitation, non-finite guard (no rclpy)."""

from __future__ import annotations

import math

import pytest

from rtht_common.errors import ConfigError, NonFiniteError
from rtht_common.params import resolve
from rtht_numerical.config import PARAMETERS, build_core, total_steps
from rtht_numerical.excitation import Excitation
from rtht_numerical.substructure import NumericalSubstructure


def _core(rate: float, excitation: Excitation, damping: float = 10.0) -> NumericalSubstructure:
    return NumericalSubstructure(mass=1.0, damping=damping, stiffness=1000.0, rate=rate, excitation=excitation)


@pytest.mark.parametrize('rate', [1000.0, 10000.0])
def test_step_response_equals_the_analytic_solution(rate: float) -> None:
    """m x'' + c x' + k x = F from rest: x = F/k (1 - e^{-s t}(cos wd t + s/wd sin wd t))."""
    force = 15.0
    core = _core(rate, Excitation(kind='step', amplitude=force))
    sigma, omega_d = 5.0, math.sqrt(1000.0 - 25.0)
    for _ in range(int(0.5 * rate)):
        core.advance(0.0, 0.0)
        t = core.time()
        analytic = force / 1000.0 * (1 - math.exp(-sigma * t) * (math.cos(omega_d * t)
                                                                  + sigma / omega_d * math.sin(omega_d * t)))
        assert core.x == pytest.approx(analytic, abs=1e-12)


def test_interface_force_includes_the_damper() -> None:
    core = _core(1000.0, Excitation(kind='step', amplitude=10.0))
    core.advance(2.0, 0.0)
    core.advance(3.0, 40.0)
    sample = core.sample()
    assert sample.damper_force == pytest.approx(40.0 * sample.v)
    assert sample.interface_force == pytest.approx(3.0 + 40.0 * sample.v)
    assert sample.step == 2 and sample.excitation == 10.0


def test_physical_force_opposes_the_excitation() -> None:
    """f - f_P with f_P = f gives no motion at all."""
    core = _core(1000.0, Excitation(kind='step', amplitude=10.0))
    for _ in range(100):
        core.advance(10.0, 0.0)
    assert core.x == 0.0 and core.v == 0.0


@pytest.mark.parametrize('bad', [float('nan'), float('inf')])
def test_non_finite_inputs_are_refused_and_state_kept(bad: float) -> None:
    core = _core(1000.0, Excitation(kind='step', amplitude=1.0))
    core.advance(0.0, 0.0)
    before = (core.x, core.v, core.step_index)
    with pytest.raises(NonFiniteError, match='f_P'):
        core.advance(bad, 0.0)
    with pytest.raises(NonFiniteError, match='c_D'):
        core.advance(0.0, bad)
    assert (core.x, core.v, core.step_index) == before


def test_sweep_is_a_linear_chirp() -> None:
    sweep = Excitation(kind='sweep', amplitude=15.0, f_start=0.1, f_end=50.0, sweep_duration=50.0)
    assert sweep.instantaneous_frequency(25.0) == pytest.approx(25.05)
    # Phase derivative equals 2 pi f(t), and the phase is continuous at the end of the sweep.
    t, dt = 10.0, 1e-6
    assert (sweep.sweep_phase(t + dt) - sweep.sweep_phase(t)) / dt == pytest.approx(2 * math.pi * 10.08, rel=1e-5)
    assert sweep.sweep_phase(50.0 + 1e-9) == pytest.approx(sweep.sweep_phase(50.0), abs=1e-6)
    for t in (0.0, 3.3, 17.25, 49.0):
        assert sweep.value(t) == pytest.approx(15.0 * math.sin(2 * math.pi * (0.1 * t + 49.9 * t * t / 100.0)),
                                               abs=1e-9)


def test_impulse_and_sine() -> None:
    impulse = Excitation(kind='impulse', amplitude=100.0, pulse_width=0.01)
    assert impulse.value(0.0) == 100.0 and impulse.value(0.0099) == 100.0 and impulse.value(0.01) == 0.0
    sine = Excitation(kind='sine', amplitude=2.0, frequency=5.0)
    assert sine.value(0.05) == pytest.approx(2.0)


def test_config_builds_the_core_and_counts_steps() -> None:
    values = resolve(PARAMETERS, {'rate': 10000.0, 'duration': 0.5})
    assert total_steps(values) == 5000
    assert build_core(values).dt == pytest.approx(1e-4)
    with pytest.raises(ConfigError):
        Excitation(kind='chirp')


def test_the_numerical_substructure_limit_aborts_before_the_state_leaves_it() -> None:
    from rtht_common.errors import TestAborted
    from rtht_numerical.excitation import Excitation
    from rtht_numerical.substructure import NumericalSubstructure

    core = NumericalSubstructure(mass=1.0, damping=0.0, stiffness=1000.0, rate=1000.0,
                                 excitation=Excitation(kind='step', amplitude=100.0), displacement_limit=0.1)
    with pytest.raises(TestAborted, match=r'numerical substructure limit: \|x_N\| = 0\.1\d* m exceeds '
                                          r'limits.displacement 0\.1 m at step \d+'):
        for _ in range(1000):  # a 100 N step on 1000 N/m overshoots to 0.2 m
            core.advance(0.0, 0.0)
    assert abs(core.x) <= 0.1  # the offending state was not taken
