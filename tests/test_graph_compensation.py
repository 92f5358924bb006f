"""Integration: compensators and identification through the node graph (separate processes)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from rtht_analysis.bag import read_test_bag
from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.metrics import sine_response
from rtht_bringup.config import read_params_file
from rtht_bringup.launcher import run_test

pytestmark = pytest.mark.graph


def _displacement_sine(frequency: float, amplitude: float, duration: float) -> dict:
    return {'mode': 'displacement', 'excitation.type': 'sine', 'excitation.frequency': frequency,
            'excitation.amplitude': amplitude, 'duration': duration}


def _lag(bag_path: Path, frequency: float, skip: int) -> float:
    bag = read_test_bag(bag_path)
    demand = bag.traces['displacement_demand']['x'][skip:]
    response = bag.traces['physical_feedback']['x'][skip:]
    return sine_response(demand, response, frequency, 1000.0)[1]


def test_lag_compensation_reduces_the_phase_lag_at_20_hz(tmp_path: Path) -> None:
    """Uncompensated, the tf2 rig lags by the phase of G(j w) less the half-sample lead of holding
    command j over (t_{j-1}, t_j] (27.9 deg at 20 Hz, 1 kHz); the inverse model removes most of it."""
    import math

    omega = 2 * math.pi * 20.0
    expected = math.degrees(math.atan2(223.8 * omega, 61660.0 - omega * omega)) - 360.0 * 20.0 * 0.0005
    base = {'numerical': _displacement_sine(20.0, 0.001, 1.0), 'rig_sim': {'actuator.model': 'tf2'}}
    plain = run_test(base, tmp_path / 'none', progress=None)
    compensated = run_test({**base, 'transfer': {'compensator': 'inverse_model'}}, tmp_path / 'inverse',
                           progress=None)
    lag_plain = _lag(plain.bag, 20.0, 500)
    lag_compensated = _lag(compensated.bag, 20.0, 500)
    assert lag_plain == pytest.approx(expected, abs=0.3)
    assert abs(lag_compensated) < 0.1 * lag_plain


def test_friction_compensation_reduces_the_low_frequency_lag_at_half_a_millimetre(tmp_path: Path) -> None:
    """Paper Fig. 7 at 0.5 mm. The servo's integral action overcomes the friction at the lowest
    frequencies, so its friction lag is largest at a few Hz: 5 Hz is tested."""
    base = {'numerical': _displacement_sine(5.0, 0.0005, 2.0),
            'rig_sim': {'actuator.model': 'servo', 'friction.coulomb': 20.0}}
    plain = run_test(base, tmp_path / 'none', progress=None)
    compensated = run_test({**base, 'transfer': {'friction_compensation.enabled': True,
                                                 'friction_compensation.coulomb': 20.0}},
                           tmp_path / 'friction', progress=None)
    lag_plain = _lag(plain.bag, 5.0, 1000)
    lag_compensated = _lag(compensated.bag, 5.0, 1000)
    assert lag_plain > 8.0
    assert lag_compensated < 0.3 * lag_plain


def test_compensator_switch_through_the_parameter_service_is_bumpless(tmp_path: Path) -> None:
    from rtht_common.testing import ParameterChanger

    tuner = ParameterChanger(node='transfer', name='compensator', value='polynomial', at_step=500)
    numerical = {**_displacement_sine(2.0, 0.005, 6.0), 'status_interval': 100,
                 'start.required_nodes': ['transfer', 'rig_sim', 'passivity', 'recorder', 'tuner']}
    config = {'numerical': numerical, 'rig_sim': {'actuator.model': 'delay'}, 'transfer': {'polynomial.delay': 0.01}}
    result = run_test(config, tmp_path / 'run', progress=None)
    assert tuner.join().successful
    bag = read_test_bag(result.bag)
    command = bag.traces['actuator_command']['x']
    demand = bag.traces['displacement_demand']['x']
    switched = int(np.argmax(np.abs(command - demand) > 1e-12))
    assert 500 <= switched < command.size - 1000, 'the switch must happen while the test runs'
    increments = np.abs(np.diff(command))
    assert increments[switched - 5:switched + 20].max() < 1.2 * increments[:switched - 5].max()
    # After the hand-over the command leads the demand by the extrapolated 10 ms.
    lead = sine_response(demand[switched + 500:], command[switched + 500:], 2.0, 1000.0)[1]
    assert lead == pytest.approx(-360 * 2.0 * 0.01, abs=1.0)


def test_identify_round_trip_through_the_graph(tmp_path: Path) -> None:
    sweep = {'mode': 'displacement', 'excitation.type': 'sweep', 'excitation.amplitude': 0.002,
             'excitation.f_start': 0.1, 'excitation.f_end': 50.0, 'excitation.sweep_duration': 8.0, 'duration': 8.0}
    run = run_test({'numerical': sweep, 'rig_sim': {'actuator.model': 'tf2'}}, tmp_path / 'sweep', progress=None)
    params = tmp_path / 'inverse.yaml'
    completed = subprocess.run(['rtht', 'identify', str(run.bag), '--params-out', str(params),
                                '--plot', str(tmp_path / 'fit.png')], capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    assert 'G(s) = 72590 / (s^2 + 223.8 s + 61660)' in completed.stdout
    transfer = resolve_graph(read_params_file(params, LOOP_NODES), LOOP_NODES)['transfer']
    assert transfer['compensator'] == 'inverse_model'
    b0, (lead, a1, a0) = transfer['inverse_model.numerator'][0], transfer['inverse_model.denominator']
    assert lead == 1.0
    assert (b0, a1, a0) == pytest.approx((72590.0, 223.8, 61660.0), rel=0.01)
    assert (tmp_path / 'fit.png').stat().st_size > 0
