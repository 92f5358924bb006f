"""The linear plants: the RTHS benchmark's control plant and a lab's own transfer function."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from rtht_common.errors import ConfigError
from rtht_rig_sim.plant import BenchmarkPlant, BenchmarkPlantParameters, transfer_function_plant
from rtht_rig_sim.specimen import Specimen

RATE = 4096.0


def sine_response(plant, frequency: float, *, rate: float = RATE, substeps: int = 3) -> complex:
    """First harmonic of the sampled x_P over that of a sampled sine command (held), after the transient,
    as the frequency response of ``x_P[j] / u[j]`` (x_P[j] read at t_{j+1})."""
    h = 1.0 / rate / substeps
    cycles_settle, cycles_fit = max(20, round(2.0 * frequency)), 20  # >= 2 s: the 67 Hz pair decays at 8/s
    steps = int(round((cycles_settle + cycles_fit) * rate / frequency))
    t = np.arange(steps) / rate
    command = np.sin(2 * math.pi * frequency * t)
    x = np.empty(steps)
    specimen = Specimen(model='linear', stiffness=0.0)
    for j in range(steps):
        for _ in range(substeps):
            x[j] = plant.step(float(command[j]), 0.0, h, specimen)
    window = slice(int(round(cycles_settle * rate / frequency)), steps)
    basis = np.exp(-2j * math.pi * frequency * t[window])
    return complex(np.sum(x[window] * basis) / np.sum(command[window] * basis))


def held_response(numerator, denominator, frequency: float, rate: float) -> complex:
    """What a plant G(s) fed by a held command answers at its sampling instants: scipy's ZOH
    equivalent G(z) at e^{j w T}, times e^{j w T} (x_P[j] is read one period after u[j])."""
    discrete = signal.cont2discrete((numerator, denominator), 1.0 / rate, method='zoh')
    _, response = signal.dfreqresp((np.squeeze(discrete[0]), discrete[1], discrete[2]),
                                   w=[2 * math.pi * frequency / rate])
    return complex(response[0] * np.exp(2j * math.pi * frequency / rate))


@pytest.mark.parametrize('frequency', [1.0, 4.0, 16.0, 64.0])  # whole samples per cycle: no leakage
def test_the_benchmark_plant_answers_its_5th_order_transfer_function(frequency: float) -> None:
    """The preprint's Eq. (21)-(22): G_P = B0 / (A5 s^5 + ... + A0), with B0 = a1 beta0, A5 = m_e, ...,
    A0 = k_e a3 beta2 + a1 beta0; times the D/A gain. The plant simulated at 4096 Hz gives that response."""
    p = BenchmarkPlantParameters()
    m, c, k = p.mass, p.damping, p.stiffness
    a1b0, a2, a3, b1, b2 = p.a1_beta0, p.a2, p.a3, p.beta1, p.beta2
    denominator = [m, c + m * a3 + m * b1, (k + c * a3 + a2) + (c + m * a3) * b1 + m * b2,
                   k * a3 + (k + c * a3 + a2) * b1 + (c + m * a3) * b2, k * a3 * b1 + (k + c * a3 + a2) * b2,
                   k * a3 * b2 + a1b0]  # written out from Eq. (22), not from the plant's code
    expected = held_response([p.gain * a1b0], denominator, frequency, RATE)
    measured = sine_response(BenchmarkPlant(p), frequency)
    assert abs(measured / expected - 1.0) < 1e-6, (measured, expected)


@pytest.mark.parametrize('substeps', [1, 5, 17])
def test_advancing_a_period_at_once_is_its_substeps_to_rounding(substeps: int) -> None:
    """``advance`` (one ZOH of the loop period, what the rig calls) against ``substeps`` calls of ``step``
    (the ZOH of each substep) on a random held command: each state agrees to 1e-11 of its range over the
    run (measured: 1.5e-12; the states span x ~ 1e-3 m to q' ~ 1e6), bit for bit with one substep."""
    rng = np.random.default_rng(substeps)
    whole, parts = BenchmarkPlant(BenchmarkPlantParameters()), BenchmarkPlant(BenchmarkPlantParameters())
    h, specimen = 1.0 / RATE / substeps, Specimen(model='linear', stiffness=0.0)
    error, scale, readings = np.zeros(5), np.zeros(5), []
    for command in 1e-3 * rng.standard_normal(2000):
        x = whole.advance(float(command), 0.0, h, substeps, specimen)
        for _ in range(substeps):
            y = parts.step(float(command), 0.0, h, specimen)
        error, scale = np.maximum(error, np.abs(whole.z - parts.z)), np.maximum(scale, np.abs(parts.z))
        readings.append((x, y))
    assert np.all(error <= 1e-11 * scale), error / scale
    if substeps == 1:
        assert np.all(error == 0.0)
    x, y = np.array(readings).T
    assert np.max(np.abs(x - y)) <= 1e-11 * np.max(np.abs(y))


def test_the_benchmark_plant_has_the_papers_static_gain_and_table_2_damping() -> None:
    p = BenchmarkPlantParameters()
    b0, denominator = p.polynomial()
    assert p.gain * b0 / denominator[-1] == pytest.approx(1.0261 * 2.1283e13 / (1190e3 * 3.3 * 9.9976e4 + 2.1283e13))
    # F1_input_file.m: c_e = 2 zeta_e sqrt(k_e m_e) = 114.2 N s/m; Table 2 prints 114.6 (0.3 % apart).
    assert p.damping == pytest.approx(2 * 0.0097 * math.sqrt(1190e3 * 29.13))
    assert p.damping == pytest.approx(114.6, rel=5e-3)


@pytest.mark.parametrize('frequency', [2.0, 10.0, 40.0])
def test_a_transfer_function_actuator_answers_its_transfer_function(frequency: float) -> None:
    denominator = np.polymul([1.0, 200.0], [1.0, 150.0, 150.0 ** 2]).tolist()  # a real pole and a 24 Hz pair
    numerator = [20.0 * 200.0, 200.0 * 150.0 ** 2]
    expected = held_response(numerator, denominator, frequency, 2000.0)
    measured = sine_response(transfer_function_plant(numerator, denominator), frequency, rate=2000.0)
    assert abs(measured / expected - 1.0) < 1e-6, (measured, expected)


@pytest.mark.parametrize(('numerator', 'denominator', 'message'), [
    ([1.0, 2.0], [1.0, 2.0], 'strictly proper'),
    ([1.0], [1.0, -3.0], 'not stable'),
    ([1.0], [0.0, 1.0], 'non-zero leading'),
    ([1.0], [5.0], 'order >= 1'),
])
def test_a_transfer_function_that_is_no_actuator_is_one_line(numerator, denominator, message) -> None:
    with pytest.raises(ConfigError, match=message) as error:
        transfer_function_plant(numerator, denominator)
    assert '\n' not in str(error.value)


def test_the_benchmark_load_cell_differences_a_ramp_like_the_feedback_force_block() -> None:
    """m x'' + c x' + k x by backward differences over the loop period: on a ramp x = r t the
    reading is k x + c r once two samples are in (and the block's zeros before)."""
    plant = BenchmarkPlant(BenchmarkPlantParameters())
    dt, rate = 1.0 / RATE, 0.01
    readings = [plant.load_cell(rate * j * dt, dt) for j in range(5)]
    p = plant.parameters
    assert readings[0] == 0.0
    for j in (2, 3, 4):
        assert readings[j] == pytest.approx(p.stiffness * rate * j * dt + p.damping * rate, rel=1e-9)
    actuator = BenchmarkPlant(p, load_cell='actuator')
    actuator.z[2] = 12.5
    assert actuator.load_cell(0.0, dt) == 12.5


def test_perturbed_plants_follow_table_2() -> None:
    """a3, beta1, beta2 and k_e are normal about their nominal values with Table 2's deviations."""
    nominal = BenchmarkPlantParameters()
    rng = np.random.default_rng(7)
    draws = [nominal.perturbed(rng) for _ in range(4000)]
    for name, sigma in (('a3', 1.3), ('beta1', 3.3), ('beta2', 3.3e3), ('stiffness', 5e4)):
        values = np.array([getattr(d, name) for d in draws])
        assert np.mean(values) == pytest.approx(getattr(nominal, name), abs=4 * sigma / math.sqrt(len(draws)))
        assert np.std(values) == pytest.approx(sigma, rel=0.05)
    assert {d.a1_beta0 for d in draws} == {nominal.a1_beta0}  # the others are not uncertain
