"""YAML as test engineers write it: ``1e3`` and ``1.4e6`` are numbers, and an error names its line (pure).

PyYAML follows YAML 1.1, where a float needs a dot *and* a signed exponent: ``1e3`` and ``1.4e6``
are text there, while ROS's own params-file parser (``rcl_yaml_param_parser``) and YAML 1.2 read
both as doubles. Every file the toolkit reads (params files, ``--set`` values, model files) goes
through :func:`load`, which adds YAML 1.2's exponent forms to PyYAML's safe schema and keeps the
rest: ``1_000`` is the integer 1000 (YAML 1.1), ``-2.5E-3`` a float, ``'1e3'`` (quoted) text. A
whole number where a float is declared is taken by :meth:`rtht_common.params.ParamSpec.coerce`,
so the rule is the same in all three places.

:func:`line_of` finds the line of a value in the text (for an error that names the file, the
line and the value).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import yaml

#: The exponent forms YAML 1.1 leaves as text: ``1e3``, ``1.4e6``, ``-2.5e+3``, ``.5E-3``, ``1_000e3``.
EXPONENT_FLOAT = re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+)$''')


class NumberLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's exponent floats (see the module docstring)."""


# Appended after the safe schema's own int and float resolvers, so it only adds forms they leave as text.
NumberLoader.add_implicit_resolver('tag:yaml.org,2002:float', EXPONENT_FLOAT, list('-+.0123456789'))


def load(text: str) -> Any:
    """The document of ``text`` (raises ``yaml.YAMLError`` as :func:`yaml.safe_load` does)."""
    return yaml.load(text, Loader=NumberLoader)  # noqa: S506 - a SafeLoader subclass


def line_of(text: str, path: Sequence[str | int]) -> int | None:
    """The 1-based line of the value at ``path`` in the YAML ``text`` (keys of mappings, indices of
    sequences; a key may also be a dotted run of nested keys, ``excitation.amplitude`` written
    either way), else the line of the deepest part of it that exists; None when not even its first
    part does, or for unparsable text."""
    try:
        node = yaml.compose(text, Loader=NumberLoader)  # noqa: S506
    except yaml.YAMLError:
        return None
    if node is None:
        return None
    line = node.start_mark.line + 1
    parts: list[str | int] = []
    for part in path:
        parts.extend(str(part).split('.') if isinstance(part, str) else [part])
    found = False
    while parts and node is not None:
        node, used = _child(node, parts)
        if node is None:
            break
        found = True
        line = node.start_mark.line + 1
        parts = parts[used:]
    return line if found or not path else None


def _child(node: yaml.Node, parts: list[str | int]) -> tuple[Any, int]:
    """The child of ``node`` that the first part(s) of ``parts`` name, and how many parts it took."""
    head = parts[0]
    if isinstance(node, yaml.SequenceNode) and isinstance(head, int):
        return (node.value[head], 1) if 0 <= head < len(node.value) else (None, 0)
    if isinstance(node, yaml.MappingNode):
        for used in range(len(parts), 0, -1):  # the longest dotted key first: ``a.b: 1`` or ``a: {b: 1}``
            key = '.'.join(str(part) for part in parts[:used])
            for key_node, value_node in node.value:
                if str(key_node.value).rstrip('/').split('/')[-1] == key or key_node.value == key:
                    return value_node, used
    return None, 0
