"""The Foxglove layout in the repository is the one the code builds, and every path in it exists."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from rtht_view.feed import DERIVED
from rtht_view.layout import layout_json
from rtht_view.schema import json_schema, parse_msg

ROOT = Path(__file__).resolve().parents[1]
MSG = ROOT.parent / 'rtht_msgs' / 'msg'
TOPICS = {'displacement_demand': 'DisplacementDemand', 'actuator_command': 'ActuatorCommand',
          'physical_feedback': 'PhysicalFeedback', 'numerical_state': 'NumericalState',
          'passivity_damping': 'PassivityDamping', 'energy': 'Energy', 'test_status': 'TestStatus', 'timing': 'Timing'}


def _schemas() -> dict[str, dict[str, Any]]:
    schemas = {f'/{topic}': json_schema(parse_msg(name, (MSG / f'{name}.msg').read_text()))
               for topic, name in TOPICS.items()}
    schemas.update({f'/view/{key}': json_schema(definition) for key, definition in DERIVED.items()})
    return schemas


def _strings(node: Any, key: str) -> list[str]:
    if isinstance(node, dict):
        found = [node[key]] if isinstance(node.get(key), str) else []
        return found + [s for value in node.values() for s in _strings(value, key)]
    if isinstance(node, list):
        return [s for value in node for s in _strings(value, key)]
    return []


def test_the_layout_file_is_what_the_code_builds() -> None:
    assert (ROOT / 'layouts' / 'rtht_live.json').read_text() == layout_json(), \
        'regenerate it: python -m rtht_view.layout > src/rtht_view/layouts/rtht_live.json'


def test_every_message_path_of_the_layout_names_a_channel_field() -> None:
    document = json.loads(layout_json())
    schemas = _schemas()
    paths = _strings(document, 'value') + _strings(document, 'path')
    assert len(paths) >= 12
    for path in paths:
        topic, _, field = re.sub(r'\{[^}]*\}', '', path).partition('.')
        assert topic in schemas, f'{path}: no channel {topic}'
        for name in [field, *re.findall(r'\{([a-z_]+)==', path)]:  # the field, and those a filter reads
            assert name in schemas[topic]['properties'], f'{path}: {topic} has no field {name}'
    assert _strings(document, 'topicPath') == ['/test_status']
    assert _strings(document, 'serviceName') == ['/view/abort']


def test_a_namespace_prefixes_every_path() -> None:
    document = json.loads(layout_json('/rig1'))
    assert all(path.startswith('/rig1/') for path in _strings(document, 'value') + _strings(document, 'path')
               + _strings(document, 'serviceName'))
