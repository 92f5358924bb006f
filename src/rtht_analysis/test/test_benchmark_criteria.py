"""J1-J9 of the RTHS benchmark on signals whose values are known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from rtht_analysis.benchmark import criteria, measured_at_demand_instants, published
from rtht_common.errors import ConfigError

RATE = 4096.0


def floors(count: int = 8192) -> np.ndarray:
    t = np.arange(count) / RATE
    envelope = np.exp(-0.3 * t)
    return np.column_stack([envelope * np.sin(2 * np.pi * f * t + phase)
                            for f, phase in ((2.1, 0.0), (5.3, 0.4), (7.7, 1.1))]) * 1e-3


def test_a_pure_delay_gives_j1() -> None:
    target = floors()
    delayed = np.concatenate([np.zeros(19), target[:-19, 0]])
    values = criteria(measured=delayed, numerical=target, reference=target, rate=RATE)
    assert values['J1'] == round(1e3 * 19 / RATE, 1)  # 4.6 ms: 19 samples at 4096 Hz


def test_a_scaled_copy_gives_j2_and_j3_and_the_reference_j4_to_j9() -> None:
    reference = floors()
    numerical = reference.copy()
    numerical[:, 1] *= 1.2  # the second floor 20 % large
    numerical[:, 2] *= 0.7  # the third 30 % small
    measured = 1.1 * numerical[:, 0]
    values = criteria(measured=measured, numerical=numerical, reference=reference, rate=RATE)
    assert values['J1'] == 0.0
    for name, expected in (('J2', 10.0), ('J3', 10.0), ('J4', 10.0), ('J5', 10.0), ('J6', 20.0), ('J7', 30.0),
                           ('J8', 20.0), ('J9', 30.0)):
        assert values[name] == pytest.approx(expected, abs=0.005), name


def test_the_criteria_refuse_one_floor_and_short_records() -> None:
    with pytest.raises(ConfigError, match='three floors'):
        criteria(measured=np.zeros(100), numerical=np.zeros((100, 1)), reference=np.zeros((100, 3)), rate=RATE)
    with pytest.raises(ConfigError, match='more than'):
        criteria(measured=np.zeros(10), numerical=np.zeros((10, 3)), reference=np.zeros((10, 3)), rate=RATE)
    with pytest.raises(ConfigError, match='cases 1-4'):
        published(5)


def test_the_measured_displacement_is_aligned_to_the_demand_instants() -> None:
    assert measured_at_demand_instants(np.array([1.0, 2.0, 3.0])).tolist() == [0.0, 1.0, 2.0]


@pytest.mark.parametrize('model', ['benchmark', 'transfer_function'])
def test_rtht_margins_refuses_a_plant_it_does_not_model(model: str) -> None:
    """The linear loop of rtht margins has no model of these plants: a refusal, not another plant's boundary."""
    from rtht_analysis.margins import margins_table

    with pytest.raises(ConfigError, match=f'actuator.model {model}'):
        margins_table({'rig_sim': {'actuator.model': model}}, low=1000.0, high=2000.0, points=2)
