"""Declarative parameter specifications shared by the nodes and the reference loop.

Each node package lists its parameters as :class:`ParamSpec` objects in a pure
module. The node declares them with ROS descriptors (:mod:`rtht_common.ros`); the
monolithic reference (``rtht_bringup.reference``) reads the same specs, so both
build their cores from identical values. Validation lives here, so a value is
rejected with the same reason whether it comes from ``--ros-args -p``, a params
file, ``ros2 param set`` or a test.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from rtht_common.errors import ConfigError

ParamValue = bool | int | float | str | list[float] | list[str]


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default, documentation and constraints.

    ``minimum``/``maximum`` are inclusive; ``exclusive_minimum`` makes the lower
    bound strict (for example a rate or a mass that must be > 0). ``choices``
    restricts a string. ``read_only`` marks structural parameters fixed at start-up.
    """

    name: str
    default: ParamValue
    description: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = True
    integer: bool = False
    check: Callable[[Any], str | None] | None = field(default=None, compare=False)

    def full_description(self) -> str:
        """Description with unit and constraints, as shown by ``ros2 param describe``."""
        parts = [self.description]
        if self.unit:
            parts.append(f'[{self.unit}]')
        if self.choices:
            parts.append('one of: ' + ', '.join(self.choices))
        if self.exclusive_minimum and self.minimum is not None:
            parts.append(f'> {self.minimum:g}')
        return ' '.join(parts)

    def validate(self, value: Any) -> str | None:
        """Return ``None`` when ``value`` is acceptable, else the reason it is not."""
        reason = self._validate_type_and_range(value)
        if reason is None and self.check is not None:
            reason = self.check(value)
        return reason

    def _validate_type_and_range(self, value: Any) -> str | None:
        default = self.default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                return f'{self.name} must be a bool, got {value!r}'
            return None
        if isinstance(default, str):
            if not isinstance(value, str):
                return f'{self.name} must be a string, got {value!r}'
            if self.choices and value not in self.choices:
                return f'{self.name} must be one of {", ".join(self.choices)}; got {value!r}'
            return None
        if isinstance(default, list):
            if not isinstance(value, (list, tuple)):
                return f'{self.name} must be a list, got {value!r}'
            for item in value:
                if isinstance(item, (int, float)) and not isinstance(item, bool):
                    if not math.isfinite(float(item)):
                        return f'{self.name} has a non-finite element {item!r}'
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{self.name} must be a number, got {value!r}'
        if self.integer and not isinstance(value, int):
            return f'{self.name} must be an integer, got {value!r}'
        number = float(value)
        if not math.isfinite(number):
            return f'{self.name} must be finite, got {value!r}'
        unit = f' {self.unit}' if self.unit else ''
        if self.minimum is not None:
            if self.exclusive_minimum and not number > self.minimum:
                return f'{self.name} must be > {self.minimum:g}{unit}, got {value!r}'
            if not self.exclusive_minimum and number < self.minimum:
                return f'{self.name} must be >= {self.minimum:g}{unit}, got {value!r}'
        if self.maximum is not None and number > self.maximum:
            return f'{self.name} must be <= {self.maximum:g}{unit}, got {value!r}'
        return None

    def coerce(self, value: Any) -> ParamValue:
        """Convert a YAML/CLI value to the spec's type (int given for a float, etc.)."""
        if isinstance(self.default, float) and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if isinstance(self.default, list) and isinstance(value, (list, tuple)):
            if all(isinstance(d, float) for d in self.default):
                return [float(v) for v in value]
            return list(value)
        return value


def resolve(specs: Sequence[ParamSpec], overrides: Mapping[str, Any] | None = None) -> dict[str, ParamValue]:
    """Defaults of ``specs`` with ``overrides`` applied and validated.

    Raises :class:`ConfigError` on an unknown name or an invalid value, with the
    same reason a node would give.
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, ParamValue] = {spec.name: spec.default for spec in specs}
    for name, raw in (overrides or {}).items():
        if name not in by_name:
            raise ConfigError(f'unknown parameter {name!r}')
        spec = by_name[name]
        value = spec.coerce(raw)
        reason = spec.validate(value)
        if reason is not None:
            raise ConfigError(reason)
        values[name] = value
    return values


def rate_spec() -> ParamSpec:
    """The loop rate, declared by every loop node (they must agree; the nodes check)."""
    return ParamSpec(
        'rate', 1000.0, 'Loop rate of the hybrid test (samples per second)', 'Hz',
        minimum=0.0, exclusive_minimum=True, maximum=100000.0,
    )
