"""Identification of G(s) from sweeps (paper sections 2.3, 3.3, Fig. 15), no ROS."""

from __future__ import annotations

import numpy as np
import pytest

from rtht_analysis.identify import SecondOrderModel, identify, inverse_model_parameters, simulate
from rtht_analysis.reference import run_reference
from rtht_common.params import resolve
from rtht_transfer.config import PARAMETERS as TRANSFER_PARAMETERS

SWEEP = {'mode': 'displacement', 'excitation.type': 'sweep', 'excitation.amplitude': 0.002,
         'excitation.f_start': 0.1, 'excitation.f_end': 50.0, 'excitation.sweep_duration': 50.0, 'duration': 50.0}
PAPER = SecondOrderModel(b0=72590.0, a1=223.8, a0=61660.0)


def _sweep_record(rig: dict, transfer: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    run = run_reference({'numerical': SWEEP, 'rig_sim': rig, 'transfer': transfer or {}, 'passivity': {'b': 0.0}})
    return run.traces['actuator_command']['x'], run.traces['physical_feedback']['x']


def test_recovers_the_papers_g_from_the_tf2_rig_within_one_percent() -> None:
    command, measured = _sweep_record({'actuator.model': 'tf2'})
    result = identify(command, measured, 1000.0)
    for name in ('b0', 'a1', 'a0'):
        assert getattr(result.model, name) == pytest.approx(getattr(PAPER, name), rel=0.01)
    assert result.max_amplitude_error_db < 0.1 and result.max_phase_error_deg < 0.5


def test_recovers_a_pure_delay() -> None:
    truth = SecondOrderModel(b0=61660.0, a1=223.8, a0=61660.0, delay=0.0023)
    t = np.arange(20000) / 1000.0
    command = 0.002 * np.sin(2 * np.pi * (0.5 * t + 25.0 * t * t / 20.0))
    result = identify(command, simulate(truth, command, 1000.0), 1000.0, with_delay=True)
    assert result.model.delay == pytest.approx(0.0023, rel=0.01)
    assert result.model.a0 == pytest.approx(61660.0, rel=0.01)


def test_servo_with_friction_compensation_fits_within_the_papers_quality() -> None:
    """Fig. 15: within 2 dB and 6 degrees over 0.1-50 Hz, and each coefficient within 5 % of the paper's
    G(s) -- the closeness the servo's gains were tuned for and the README quotes (b0 -4.8 %, a1 -1.9 %,
    a0 +2.3 %)."""
    command, measured = _sweep_record({'actuator.model': 'servo', 'friction.coulomb': 10.0},
                                      {'friction_compensation.enabled': True, 'friction_compensation.coulomb': 10.0})
    result = identify(command, measured, 1000.0)
    assert result.max_amplitude_error_db < 2.0
    assert result.max_phase_error_deg < 6.0
    assert result.model.a0 == pytest.approx(PAPER.a0, rel=0.05)
    assert result.model.a1 == pytest.approx(PAPER.a1, rel=0.05)
    assert result.model.b0 == pytest.approx(PAPER.b0, rel=0.05)


def test_inverse_model_parameters_are_valid_transfer_parameters() -> None:
    values = resolve(TRANSFER_PARAMETERS, inverse_model_parameters(SecondOrderModel(1.0, 2.0, 3.0, 0.001)))
    assert values['compensator'] == 'inverse_model'
    assert values['inverse_model.denominator'] == [1.0, 2.0, 3.0] and values['polynomial.delay'] == 0.001
