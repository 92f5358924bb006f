"""The view's JSON schemas come from our message definitions: every field, its unit, its JSON form."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from rtht_view.schema import json_schema, parse_msg, to_json, unit_of

MSG = Path(__file__).resolve().parents[2] / 'rtht_msgs' / 'msg'
DEFINITIONS = {path.stem: parse_msg(f'rtht_msgs/msg/{path.stem}', path.read_text())
               for path in sorted(MSG.glob('*.msg'))}


def _declared_fields(text: str) -> list[str]:
    """Field names of a .msg, read independently of the parser: non-comment lines without '='."""
    names = []
    for line in text.splitlines():
        code = line.split('#', 1)[0].strip()
        if code and '=' not in code:
            names.append(code.split()[1])
    return names


@pytest.mark.parametrize('name', sorted(DEFINITIONS))
def test_every_field_of_every_message_is_in_its_schema_in_order(name: str) -> None:
    schema = json_schema(DEFINITIONS[name])
    assert list(schema['properties']) == _declared_fields((MSG / f'{name}.msg').read_text())
    assert schema['required'] == list(schema['properties'])
    json.dumps(schema)  # serialisable as it is sent


def test_units_are_the_messages_own_in_si() -> None:
    fields = {(message, field.name): field.unit for message, definition in DEFINITIONS.items()
              for field in definition.fields}
    assert fields['DisplacementDemand', 'x'] == 'm' and fields['DisplacementDemand', 'v'] == 'm/s'
    assert fields['PhysicalFeedback', 'f'] == 'N' and fields['Energy', 'delta_e'] == 'J'
    assert fields['Energy', 'damper_rate'] == 'N s/m' and fields['Energy', 'gain'] == 'N s/(J m)'
    assert fields['Timing', 'rate'] == 'Hz' and fields['Timing', 'loop_latency_p99_ms'] == 'ms'
    assert fields['Timing', 'test_wall_time_s'] == 's'
    # a parenthesis of words is not a unit
    assert fields['LinkEvent', 'topic'] == '' and unit_of('relayed (both directions)') == ''
    # every float of a loop message has its unit
    for message in ('DisplacementDemand', 'ActuatorCommand', 'PhysicalFeedback', 'NumericalState', 'Energy',
                    'PassivityDamping'):
        for field in DEFINITIONS[message].fields:
            if field.element == 'float64':
                assert field.unit, f'{message}.{field.name} has no unit'


def test_a_state_field_names_its_constants() -> None:
    state = json_schema(DEFINITIONS['TestStatus'])['properties']['state']
    assert state['type'] == 'integer'
    for word in ('1 STATE_RUNNING', '2 STATE_FINISHED', '3 STATE_ABORTED', '4 STATE_READY'):
        assert word in state['description']


def test_a_message_becomes_json_of_its_schema_with_the_stamp_and_no_nan() -> None:
    definition = DEFINITIONS['NumericalState']
    header = SimpleNamespace(stamp=SimpleNamespace(sec=12, nanosec=5_000_000), frame_id='')
    message = SimpleNamespace(header=header, step=7, x=0.001, v=-0.2, excitation=float('nan'), interface_force=3.0,
                              damper_force=0.0, damper_rate=float('inf'), dof_x=[0.1, 0.2], dof_v=[])
    data = to_json(message, definition)
    assert data['header'] == {'stamp': {'sec': 12, 'nsec': 5_000_000}, 'frame_id': ''}
    assert data['step'] == 7 and data['x'] == 0.001 and data['dof_x'] == [0.1, 0.2] and data['dof_v'] == []
    assert data['excitation'] is None and data['damper_rate'] is None  # JSON has no NaN or infinity
    text = json.dumps(data, allow_nan=False)
    schema = json_schema(definition)['properties']
    for name, value in json.loads(text).items():
        kind = schema[name]['type']
        expected = {'number': (float, type(None)), 'integer': int, 'object': dict, 'array': list}[kind]
        assert isinstance(value, expected), name
    assert math.isclose(data['v'], -0.2)
