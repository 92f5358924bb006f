"""Numbers as test engineers write them, by one rule for every file the toolkit reads (no rclpy)."""

from __future__ import annotations

import pytest
import yaml

from rtht_common.yaml_text import line_of, load


@pytest.mark.parametrize(('text', 'number'), [
    ('1e3', 1000.0), ('1.4e6', 1.4e6), ('-2.5E-3', -2.5e-3), ('1_000', 1000), ('.5e3', 500.0), ('+2e-1', 0.2),
    ('1000', 1000), ('25.0', 25.0), ('1.5e+3', 1500.0),
])
def test_the_four_spellings_and_the_usual_ones_are_numbers(text: str, number: float) -> None:
    assert load(text) == number and type(load(text)) is type(number)
    assert load(f'b: {text}') == {'b': number} and load(f'[{text}, 1.0]') == [number, 1.0]


def test_what_pyyaml_alone_reads_as_text_is_the_difference() -> None:
    """The rule adds YAML 1.2's exponent floats (what ROS's own params-file parser reads as doubles)
    to PyYAML's safe schema, and nothing else."""
    assert yaml.safe_load('1e3') == '1e3' and yaml.safe_load('1.4e6') == '1.4e6'
    for text in ('abc', '1e', 'e3', '1.2.3', 'inf', '1e3x', 'servo'):
        assert load(text) == yaml.safe_load(text), text
        assert isinstance(load(text), str), text
    assert load("'1e3'") == '1e3' and load('"1.4e6"') == '1.4e6'  # quoted is text
    assert load('true') is True


def test_a_value_is_found_by_its_line_nested_or_dotted() -> None:
    text = ('/**/passivity:\n  ros__parameters:\n    b: abc\n    excitation:\n      amplitude: 1e3\n'
            'rig_sim:\n  ros__parameters:\n    specimen.stiffness: x\n'
            'mass:\n  - [1.0, 0.0]\n  - [0.0, abc]\n')
    assert line_of(text, ['/**/passivity', 'ros__parameters', 'b']) == 3
    assert line_of(text, ['/**/passivity', 'ros__parameters', 'excitation.amplitude']) == 5
    assert line_of(text, ['rig_sim', 'ros__parameters', 'specimen.stiffness']) == 8
    assert line_of(text, ['mass', 1, 1]) == 11
    assert line_of(text, ['mass', 5]) == 10  # the deepest part that exists: the matrix
    assert line_of(text, ['no_such_key']) is None
    assert line_of(':::\n - [', ['a']) is None
