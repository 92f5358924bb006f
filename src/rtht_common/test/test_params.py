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


def test_type_hints_fit_the_value_typed() -> None:
    """The hint suggests a spelling only where there is one: 25 -> 25.0, '1e3' (text to ROS) -> 1000.0;
    text that is no number, and a non-finite number, get no made-up example."""
    b = ParamSpec('b', 1.0, 'gain', 'N s/(J m)', minimum=0.0)
    assert b.type_hint(25) == 'b is a double parameter in N s/(J m); got 25: write it as 25.0'
    assert b.type_hint('1e3') == "b is a double parameter in N s/(J m); got '1e3', which ROS reads as text: " \
                                 'write it as 1000.0'
    assert b.type_hint('abc') == "b is a double parameter in N s/(J m); got 'abc', which is text, not a number: " \
                                 'write a number such as 1.0'
    assert b.type_hint('nan') == "b is a double parameter in N s/(J m); got 'nan': it must be a finite number"
    assert '25.0' not in b.type_hint('abc') + b.type_hint('nan')
    order = ParamSpec('order', 2, 'order', integer=True)
    assert order.type_hint(2.5) == 'order is an integer parameter; got 2.5: write a whole number such as 2'
    flag = ParamSpec('enabled', True, 'on')
    assert flag.type_hint('yes') == "enabled is a boolean parameter; got 'yes': write true or false"
