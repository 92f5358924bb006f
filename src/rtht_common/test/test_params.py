"""Parameter specifications: validation reasons a test engineer can act on."""

from __future__ import annotations

import pytest

from rtht_common.errors import ConfigError
from rtht_common.params import ParamSpec, resolve

GAIN = ParamSpec('b', 1.0, 'gain', 'N s/(J m)', minimum=0.0, read_only=False)
RATE = ParamSpec('rate', 1000.0, 'rate', 'Hz', minimum=0.0, exclusive_minimum=True, maximum=1e5)
MODEL = ParamSpec('model', 'servo', 'model', choices=('ideal', 'servo'))


def test_accepts_valid_values() -> None:
    assert GAIN.validate(0.0) is None
    assert RATE.validate(10000.0) is None
    assert MODEL.validate('ideal') is None


@pytest.mark.parametrize('value, reason', [
    (-1.0, 'b must be >= 0 N s/(J m), got -1.0'),
    (float('nan'), 'b must be finite'),
    (float('inf'), 'b must be finite'),
    ('high', 'b must be a number'),
    (True, 'b must be a number'),
])
def test_rejects_bad_gains_with_a_reason(value: object, reason: str) -> None:
    result = GAIN.validate(value)
    assert result is not None and reason in result


def test_exclusive_minimum_and_choices() -> None:
    assert 'rate must be > 0 Hz' in str(RATE.validate(0.0))
    assert 'must be one of ideal, servo' in str(MODEL.validate('tf3'))


def test_resolve_coerces_and_rejects_unknown_names() -> None:
    assert resolve([GAIN], {'b': 25})['b'] == 25.0
    with pytest.raises(ConfigError, match="unknown parameter 'gain'"):
        resolve([GAIN], {'gain': 1.0})
    with pytest.raises(ConfigError, match='b must be >= 0'):
        resolve([GAIN], {'b': -2})
