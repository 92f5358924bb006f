"""The parameters the live view offers, and how a set from the view reaches the node that owns it (pure).

A node's run-time parameters (those not declared ``read_only``: what ``ros2 param set`` may change
mid-test, e.g. the passivity gain ``b``) appear in the view as ``<node>.<parameter>``
(``passivity.b``). Setting one goes to that node's ``set_parameters`` service -- the same request
``ros2 param set`` sends -- so it is validated by the node's own callbacks and a refusal carries the
node's own reason. The view converts a whole number to a float for a double parameter (the
Foxglove protocol's JSON cannot tell ``25`` from ``25.0``); any other value goes as typed, for the
node to accept or refuse (``"abc"`` for ``b``: refused with the node's hint).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, replace
from typing import Any

from rtht_common.params import suggestion

#: Why a read-only view refuses a set or an abort.
READ_ONLY = 'read-only view (view read_only true): {what} from the view is refused'


class Refused(Exception):
    """A request from the view that is refused; the message says why."""


@dataclass(frozen=True)
class RemoteParameter:
    """A run-time parameter of a node of the graph, as last known to the view."""

    node: str  # the node's full name, e.g. /passivity or /site_b/transfer
    label: str  # what the view calls the node: its base name (passivity)
    name: str
    kind: str  # 'double', 'integer', 'bool', 'string', 'double array', ...
    value: Any
    description: str = ''

    @property
    def full_name(self) -> str:
        return f'{self.label}.{self.name}'


def coerce(parameter: RemoteParameter, value: Any) -> Any:
    """The value to send for ``value``: a whole number becomes a float for a double parameter
    (and its items for a double array); anything else is sent as it came."""
    def number(item: Any) -> bool:
        return isinstance(item, (int, float)) and not isinstance(item, bool)

    if parameter.kind == 'double' and number(value):
        return float(value)
    if parameter.kind == 'double array' and isinstance(value, list) and all(number(v) for v in value):
        return [float(v) for v in value]
    return value


class ParameterTable:
    """The view's copy of the graph's run-time parameters, safe to read from the server's threads."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._by_name: dict[str, RemoteParameter] = {}

    def add(self, parameter: RemoteParameter) -> None:
        with self._lock:
            self._by_name[parameter.full_name] = parameter

    def update(self, node: str, name: str, value: Any) -> RemoteParameter | None:
        """Note a new value (a parameter event or a set's answer); the entry, or None if not offered."""
        with self._lock:
            for key, parameter in self._by_name.items():
                if parameter.node == node and parameter.name == name:
                    self._by_name[key] = replace(parameter, value=value)
                    return self._by_name[key]
        return None

    def get(self, names: list[str]) -> list[RemoteParameter]:
        """The parameters named (every one for an empty list; unknown names are left out)."""
        with self._lock:
            if not names:
                return sorted(self._by_name.values(), key=lambda p: p.full_name)
            return [self._by_name[name] for name in names if name in self._by_name]

    def route(self, full_name: str) -> RemoteParameter:
        """The parameter a set of ``full_name`` goes to; :class:`Refused` when the view offers none."""
        with self._lock:
            parameter = self._by_name.get(full_name)
            known = list(self._by_name)
        if parameter is None:
            raise Refused(f'{full_name}: the view offers no such run-time parameter{suggestion(full_name, known)} '
                          '(names are <node>.<parameter>; structural parameters are fixed for the test)')
        return parameter
