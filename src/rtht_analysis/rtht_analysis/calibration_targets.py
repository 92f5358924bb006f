"""What a rig is calibrated to: the targets file ``rtht calibrate`` reads (pure).

The paper's figures as numbers, in SI units (the paper's mm and N/mm converted here):

* ``boundary`` (Fig. 10): the critical stiffness of the *frictionless* servo in the exact sampled
  loop (``rtht margins``), 2.4 N/mm = 2400 N/m, within ``tolerance`` (relative);
* ``identification`` (Fig. 15): the paper's ``G(s) = 72590 / (s^2 + 223.8 s + 61660)`` that the
  second-order fit of the rig's sweep at ``amplitude`` must match within the paper's own agreement
  figures, 2 dB and 6 degrees over 0.1-50 Hz;
* ``actuator`` (Fig. 7): the compensated lag at 0.5 mm at least ``marked_ratio`` times that at
  2 mm (our reading of "markedly higher"; the other Fig. 7 targets are orderings);
* ``sweep`` (Fig. 11): the 15 N sweep, unstable at b = 0 after the hybrid resonance, finishing
  at each of ``finishing_gains``;
* ``limit_cycle`` (Fig. 16a): the uncompensated ``frequency`` sine of ``displacement`` on the
  emulated system over ``duration`` s, with a spurious response of at least ``min_peak`` in
  every ``window`` of its second half, at the friction levels and ``1 +- friction_spread`` times
  them, and the describing function's amplitude within ``describing_tolerance`` of each run's.

``rig`` holds what is not fitted (the armature's mass, the friction law, the bristles, the
specimen); ``search`` the friction levels and shapes the fit tries. Every key is optional (the
defaults are the paper's); a key that is not one, or a value of the wrong kind, is refused in
one line naming the file, the line and the key.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import yaml

from rtht_common import yaml_text
from rtht_common.errors import ConfigError, yaml_error_text


@dataclass(frozen=True)
class BoundaryTarget:
    """Fig. 10: the frictionless loop's critical stiffness (N/m) and its relative tolerance."""

    critical_stiffness: float = 2400.0
    tolerance: float = 0.03


@dataclass(frozen=True)
class IdentificationTarget:
    """Fig. 15: the G(s) to match, the sweep identified (m, with friction compensation or not), the tolerances."""

    numerator: float = 72590.0
    a1: float = 223.8
    a0: float = 61660.0
    amplitude: float = 0.002
    compensated: bool = True
    max_amplitude_error_db: float = 2.0
    max_phase_error_deg: float = 6.0


@dataclass(frozen=True)
class ActuatorTarget:
    """Fig. 7: compensated lag at the smallest sweep amplitude over that at the largest, at least."""

    marked_ratio: float = 1.5


@dataclass(frozen=True)
class SweepTarget:
    """Fig. 11: the sweep's force amplitude (N) and the gains at which it must finish (N s/(J m))."""

    amplitude: float = 15.0
    finishing_gains: tuple[float, ...] = (1.0, 25.0)


@dataclass(frozen=True)
class LimitCycleTarget:
    """Fig. 16a: the drive (Hz, m on the emulated system, s) and what its spurious response must be (m, s)."""

    frequency: float = 0.1
    displacement: float = 0.005
    duration: float = 60.0
    min_peak: float = 5e-5
    window: float = 1.0
    friction_spread: float = 0.1
    describing_tolerance: float = 0.2


@dataclass(frozen=True)
class Search:
    """The friction candidates: Coulomb levels (N), F_S / F_C, Stribeck velocities (m/s)."""

    coulomb: tuple[float, ...] = (5.0, 7.0, 10.0)
    static_ratio: tuple[float, ...] = (2.0, 3.0)
    stribeck_velocity: tuple[float, ...] = (0.005, 0.01)


#: The rig values the fit holds (rig_sim parameter names): LuGre on the 2 kg armature (Table 1) with
#: 10 um of pre-sliding at 10 N and the bristle mode damped at zeta = 0.5, the cubic specimen.
FIXED_RIG: dict[str, Any] = {'actuator.model': 'servo', 'actuator.mass': 2.0, 'actuator.ki': 0.0,
                             'friction.model': 'lugre', 'friction.viscous': 0.0,
                             'friction.bristle_stiffness': 1e6, 'friction.bristle_damping': 1414.2,
                             'specimen.model': 'cubic'}


@dataclass(frozen=True)
class Targets:
    """The whole targets file (module docstring); ``rate``: the loop rate of every check (Hz)."""

    rate: float = 1000.0
    rig: dict[str, Any] = field(default_factory=lambda: dict(FIXED_RIG))
    boundary: BoundaryTarget = BoundaryTarget()
    identification: IdentificationTarget = IdentificationTarget()
    actuator: ActuatorTarget = ActuatorTarget()
    sweep: SweepTarget = SweepTarget()
    limit_cycle: LimitCycleTarget = LimitCycleTarget()
    search: Search = Search()


_SECTIONS: dict[str, type] = {'boundary': BoundaryTarget, 'identification': IdentificationTarget,
                              'actuator': ActuatorTarget, 'sweep': SweepTarget, 'limit_cycle': LimitCycleTarget,
                              'search': Search}


def _close(name: str, choices: list[str]) -> str:
    found = difflib.get_close_matches(name, choices, n=1)
    return f" (did you mean '{found[0]}'?)" if found else ''


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def _coerce(kind: Any, value: Any, key: str) -> Any:
    """``value`` as the field's type wants, or ConfigError naming ``key``."""
    if kind is bool or kind == 'bool':
        if not isinstance(value, bool):
            raise ConfigError(f'{key} must be true or false, got {value!r}')
        return value
    if kind in (float, 'float'):
        number = _number(value)
        if number is None:
            raise ConfigError(f'{key} must be a number, got {value!r}')
        return number
    numbers = value if isinstance(value, list) else [value]
    out = tuple(_number(item) for item in numbers)
    if not out or any(item is None for item in out):
        raise ConfigError(f'{key} must be a number or a list of numbers, got {value!r}')
    return out


def _section(kind: type, values: Any, name: str) -> Any:
    if not isinstance(values, Mapping):
        raise ConfigError(f'{name} must be a mapping of its targets, got {values!r}')
    known = {f.name: f for f in fields(kind)}
    parsed = {}
    for key, value in values.items():
        if key not in known:
            raise ConfigError(f"{name}.{key} is not a target of {name}{_close(str(key), list(known))}")
        parsed[key] = _coerce(known[key].type, value, f'{name}.{key}')
        if isinstance(parsed[key], float) and parsed[key] < 0.0 or (
                isinstance(parsed[key], tuple) and any(v <= 0.0 for v in parsed[key]) and name == 'search'):
            raise ConfigError(f'{name}.{key} must be positive, got {value!r}')
    return kind(**parsed)


def parse_targets(document: Any) -> Targets:
    """:class:`Targets` from a loaded targets document (ConfigError naming the key otherwise)."""
    if document is None:
        return Targets()
    if not isinstance(document, Mapping):
        raise ConfigError('a targets file is a mapping of sections (boundary, identification, ...)')
    known = ['rate', 'rig', *_SECTIONS]
    parsed: dict[str, Any] = {}
    for key, value in document.items():
        if key not in known:
            raise ConfigError(f"{key} is not a section of a targets file{_close(str(key), known)}")
        if key == 'rate':
            parsed['rate'] = _coerce(float, value, 'rate')
            if not parsed['rate'] > 0.0:
                raise ConfigError(f'rate must be positive, got {value!r}')
        elif key == 'rig':
            if not isinstance(value, Mapping):
                raise ConfigError(f'rig must be a mapping of rig_sim parameters, got {value!r}')
            parsed['rig'] = {**FIXED_RIG, **flatten(value)}
        else:
            parsed[key] = _section(_SECTIONS[key], value, key)
    return Targets(**parsed)


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested keys as ROS's dotted parameter names (``friction: {coulomb: 5}`` -> ``friction.coulomb``)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out.update(flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def load_targets(text: str, *, source: str) -> Targets:
    """:class:`Targets` from the text of a targets file; an error is one line, ``source:line: what``."""
    try:
        document = yaml_text.load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f'{source}: not YAML: {yaml_error_text(error)}') from None
    try:
        return parse_targets(document)
    except ConfigError as error:
        key = str(error).split(' ', 1)[0]
        line = yaml_text.line_of(text, [key]) if '.' in key or key.isidentifier() else None
        raise ConfigError(f'{source}:{line}: {error}' if line else f'{source}: {error}') from None
