"""JSON schemas of our messages for the live view, read from the ``.msg`` files themselves (pure).

The Foxglove app plots JSON messages by field name, and shows a channel's JSON schema as the
description of each field. The schema of every channel is made here from the message
definition that ``rosidl`` built the topic's type from (``share/rtht_msgs/msg/*.msg``): the
field names are the message's, and each field's description is its comment, with the SI unit
in brackets (``x_N, numerical substructure displacement (m)`` -> unit ``m``), so the view can
never disagree with the messages it relays.

A ``std_msgs/Header`` becomes ``{"stamp": {"sec", "nsec"}, "frame_id"}`` (Foxglove's time
object); a non-finite number becomes ``null`` (JSON has no NaN).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

#: Unit symbols a parenthesised comment may be made of (with numbers, spaces, ``/``, ``^`` and ``*``).
_UNIT_SYMBOLS = frozenset({'m', 's', 'N', 'J', 'W', 'Hz', 'kg', 'ms', 'us', 'rad', 'Pa', 'mm', '%'})
_PRIMITIVES = {'float64': 'number', 'float32': 'number', 'uint64': 'integer', 'int64': 'integer',
               'uint32': 'integer', 'int32': 'integer', 'uint16': 'integer', 'int16': 'integer',
               'uint8': 'integer', 'int8': 'integer', 'bool': 'boolean', 'string': 'string'}
HEADER = 'std_msgs/Header'


@dataclass(frozen=True)
class Field:
    """One field of a message definition: name, ROS type (``float64``, ``int64[]``, ``std_msgs/Header``),
    comment and the SI unit taken from it ('' when it has none)."""

    name: str
    ros_type: str
    comment: str = ''
    unit: str = ''

    @property
    def array(self) -> bool:
        return self.ros_type.endswith('[]')

    @property
    def element(self) -> str:
        return self.ros_type[:-2] if self.array else self.ros_type


@dataclass(frozen=True)
class MessageDefinition:
    """A parsed ``.msg``: its fields in order and its constants (name -> value text)."""

    name: str
    fields: tuple[Field, ...]
    constants: tuple[tuple[str, str], ...] = ()


def unit_of(comment: str, name: str = '') -> str:
    """The SI unit a field comment gives in parentheses (``(N s/m)`` -> ``N s/m``), else from a
    ``_ms`` / ``_s`` name suffix, else ''. A parenthesis of words (``(both directions)``) is not a unit."""
    for group in _parenthesised(comment):
        tokens = [token for token in re.split(r'[\s/^*()·-]+', group) if token]
        if tokens and all(token in _UNIT_SYMBOLS or token.isdigit() for token in tokens):
            return group
    if name.endswith('_ms'):
        return 'ms'
    if name.endswith('_s'):
        return 's'
    return ''


def _parenthesised(text: str) -> list[str]:
    """The contents of the top-level parenthesised groups of ``text``, in order."""
    groups, depth, start = [], 0, 0
    for index, char in enumerate(text):
        if char == '(':
            if depth == 0:
                start = index + 1
            depth += 1
        elif char == ')' and depth:
            depth -= 1
            if depth == 0:
                groups.append(text[start:index].strip())
    return groups


def parse_msg(name: str, text: str) -> MessageDefinition:
    """Parse a ROS 2 ``.msg`` definition (fields, constants, trailing comments)."""
    fields: list[Field] = []
    constants: list[tuple[str, str]] = []
    for raw in text.splitlines():
        line, _, comment = raw.partition('#')
        line, comment = line.strip(), comment.strip()
        if not line:
            continue
        ros_type, _, rest = line.partition(' ')
        rest = rest.strip()
        if '=' in rest:
            constant, _, value = rest.partition('=')
            constants.append((constant.strip(), value.strip()))
            continue
        field_name = rest.split()[0]
        fields.append(Field(field_name, ros_type, comment, unit_of(comment, field_name)))
    return MessageDefinition(name, tuple(fields), tuple(constants))


def json_schema(definition: MessageDefinition, *, title: str = '') -> dict[str, Any]:
    """The JSON schema of a message definition (Foxglove's ``jsonschema`` encoding)."""
    properties: dict[str, Any] = {}
    for field in definition.fields:
        properties[field.name] = _field_schema(field, definition.constants)
    return {'title': title or definition.name, 'type': 'object', 'properties': properties,
            'required': [field.name for field in definition.fields]}


def _field_schema(field: Field, constants: Sequence[tuple[str, str]]) -> dict[str, Any]:
    if field.element == HEADER:
        schema: dict[str, Any] = {'type': 'object', 'properties': {
            'stamp': {'type': 'object', 'description': 'the test timeline: test start + step / rate',
                      'properties': {'sec': {'type': 'integer'}, 'nsec': {'type': 'integer'}}},
            'frame_id': {'type': 'string'}}}
    else:
        kind = _PRIMITIVES.get(field.element)
        if kind is None:
            raise ValueError(f'field {field.name}: type {field.ros_type} has no JSON form in the view')
        schema = {'type': kind}
        if field.array:
            schema = {'type': 'array', 'items': schema}
    description = field.comment
    if field.unit and f'({field.unit})' not in description:
        description = f'{description} ({field.unit})'.strip()
    if field.name == 'state' and constants:
        description = (description + ' ' + ', '.join(f'{value} {name}' for name, value in constants)).strip()
    if description:
        schema['description'] = description
    if field.unit:
        schema['unit'] = field.unit  # an annotation (JSON Schema ignores unknown keywords)
    return schema


def to_json(message: Any, definition: MessageDefinition) -> dict[str, Any]:
    """A message (anything with the definition's fields as attributes) as the schema's JSON object."""
    out: dict[str, Any] = {}
    for field in definition.fields:
        value = getattr(message, field.name)
        if field.element == HEADER:
            out[field.name] = {'stamp': {'sec': int(value.stamp.sec), 'nsec': int(value.stamp.nanosec)},
                               'frame_id': str(value.frame_id)}
        elif field.array:
            out[field.name] = [_scalar(item, field.element) for item in value]
        else:
            out[field.name] = _scalar(value, field.element)
    return out


def _scalar(value: Any, ros_type: str) -> Any:
    kind = _PRIMITIVES[ros_type]
    if kind == 'number':
        number = float(value)
        return number if math.isfinite(number) else None
    if kind == 'integer':
        return int(value)
    if kind == 'boolean':
        return bool(value)
    return str(value)
