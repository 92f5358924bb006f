"""Exact ZOH discretisation against scipy's matrix exponential and analytic responses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from rtht_common.errors import ConfigError
from rtht_common.second_order import SecondOrderZOH, transition


@pytest.mark.parametrize('damping', [0.0, 10.0, 63.2455532, 200.0, 5000.0])
@pytest.mark.parametrize('h', [1e-4, 1e-3, 2e-2])
def test_transition_matches_expm(damping: float, h: float) -> None:
    mass, stiffness = 1.0, 1000.0  # critical damping at c = 2 sqrt(k m) = 63.2455532
    a = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
    reference = expm(a * h)
    phi = transition(mass=mass, damping=damping, stiffness=stiffness, h=h)
    assert np.allclose([[phi.p11, phi.p12], [phi.p21, phi.p22]], reference, rtol=1e-10, atol=1e-13)


def test_free_response_is_exact_at_the_samples() -> None:
    mass, damping, stiffness, h = 1.0, 10.0, 1000.0, 1e-3
    zoh = SecondOrderZOH(mass=mass, damping=damping, stiffness=stiffness, h=h)
    sigma = damping / (2 * mass)
    omega_d = math.sqrt(stiffness / mass - sigma ** 2)
    x, v = 0.01, 0.0
    for j in range(1, 2001):
        x, v = zoh.step(x, v, 0.0)
        t = j * h
        analytic = 0.01 * math.exp(-sigma * t) * (math.cos(omega_d * t) + sigma / omega_d * math.sin(omega_d * t))
        assert x == pytest.approx(analytic, abs=1e-13)


def test_step_response_settles_on_the_static_deflection() -> None:
    zoh = SecondOrderZOH(mass=1.0, damping=10.0, stiffness=1000.0, h=1e-3)
    x = v = 0.0
    for _ in range(5000):
        x, v = zoh.step(x, v, 15.0)
    assert x == pytest.approx(15.0 / 1000.0, rel=1e-9)
    assert abs(v) < 1e-9


def test_extra_damping_is_exact_and_cached() -> None:
    base = SecondOrderZOH(mass=1.0, damping=10.0, stiffness=1000.0, h=1e-3)
    heavy = SecondOrderZOH(mass=1.0, damping=510.0, stiffness=1000.0, h=1e-3)
    assert base.step(0.01, 0.2, 3.0, extra_damping=500.0) == heavy.step(0.01, 0.2, 3.0)
    # A huge damper rate stays stable (implicit treatment), unlike an explicit force.
    x, v = 0.01, 1.0
    for _ in range(100):
        x, v = base.step(x, v, 0.0, extra_damping=1e7)
    assert abs(v) < 1e-3 and abs(x) < 0.02


@pytest.mark.parametrize('kwargs', [dict(mass=0.0), dict(stiffness=0.0), dict(damping=-1.0), dict(h=float('nan'))])
def test_invalid_parameters_are_rejected(kwargs: dict[str, float]) -> None:
    values = dict(mass=1.0, damping=10.0, stiffness=1000.0, h=1e-3) | kwargs
    with pytest.raises(ConfigError):
        SecondOrderZOH(**values)
