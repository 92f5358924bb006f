"""Declarative parameter specifications shared by the nodes and the reference loop.

Each node package lists its parameters as :class:`ParamSpec` objects in a pure
module. The node declares them with ROS descriptors (:mod:`rtht_common.ros`); the
monolithic reference (``rtht_analysis.reference``) reads the same specs, so both
build their cores from identical values. Validation lives here, so a value is
rejected with the same reason whether it comes from ``--ros-args -p``, a params
file, ``ros2 param set`` or a test.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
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

    def constraint_text(self) -> str:
        """The constraints in words: ``>= 0``, ``> 0, <= 100000``, ``one of: a, b`` ('' when none)."""
        if self.choices:
            return 'one of: ' + ', '.join(self.choices)
        parts = []
        if self.minimum is not None:
            parts.append(f'{">" if self.exclusive_minimum else ">="} {self.minimum:g}')
        if self.maximum is not None:
            parts.append(f'<= {self.maximum:g}')
        if self.integer:
            parts.append('integer')
        return ', '.join(parts)

    def kind(self) -> str:
        """The ROS type of the parameter, as ``ros2 param describe`` names it."""
        default = self.default
        if isinstance(default, bool):
            return 'boolean'
        if isinstance(default, str):
            return 'string'
        if isinstance(default, list):
            return 'string array' if default and isinstance(default[0], str) else 'double array'
        return 'integer' if self.integer or isinstance(default, int) else 'double'

    def type_hint(self, value: Any) -> str:
        """Why ``value`` has the wrong ROS type for this parameter, and how to write it.

        ROS parameters are strictly typed (``ros2 param set /passivity b 25`` sends an
        integer to a double parameter); the hint shows the spelling that is accepted.
        """
        kind = self.kind()
        unit = f' in {self.unit}' if self.unit else ''
        article = 'an' if kind[0] in 'aeiou' else 'a'
        head = f'{self.name} is {article} {kind} parameter{unit}; got {value!r}'
        if kind == 'double' and isinstance(value, int) and not isinstance(value, bool):
            return f'{head}: write it as {float(value)!r}'
        if kind == 'double' and isinstance(value, str):
            try:
                number = float(value)
            except ValueError:
                return f'{head}, which is text, not a number: write a number such as {self._example_number()}'
            if not math.isfinite(number):
                return f'{head}: it must be a finite number'
            # ROS reads 1e3 (no dot) as text; the dotted spelling is a double
            return f'{head}, which ROS reads as text: write it as {number!r}'
        if kind == 'double array' and isinstance(value, (list, tuple)):
            try:
                return f'{head}: write it as [' + ', '.join(repr(float(v)) for v in value) + ']'
            except (TypeError, ValueError):
                return f'{head}: write a list of numbers such as [1.0, 2.0]'
        if kind == 'boolean':
            return f'{head}: write true or false'
        if kind == 'integer':
            return f'{head}: write a whole number such as {self.default!r}'
        if kind == 'double':
            return f'{head}: write a number such as {self._example_number()}'
        example = {'string': "'text'", 'double array': '[1.0, 2.0]', 'string array': "['a', 'b']"}[kind]
        return f'{head}: write it as {example}'

    def _example_number(self) -> str:
        """A number this parameter accepts, to show in a hint (its default)."""
        default = self.default
        return repr(float(default)) if isinstance(default, (int, float)) and not isinstance(default, bool) else '1.0'

    def full_description(self) -> str:
        """Description with unit and constraints, as shown by ``ros2 param describe``."""
        parts = [self.description]
        if self.unit:
            parts.append(f'[{self.unit}]')
        constraint = self.constraint_text()
        if constraint:
            parts.append(f'({constraint})')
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
            strings = bool(default) and isinstance(default[0], str)
            for item in value:
                if strings:
                    if not isinstance(item, str):
                        return f'{self.name} is a list of names; item {item!r} is not a string'
                elif isinstance(item, bool) or not isinstance(item, (int, float)):
                    return f'{self.name} is a list of numbers; item {item!r} is not a number'
                elif not math.isfinite(float(item)):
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
        """Convert a YAML/CLI value to the spec's type where that loses nothing (an int for a float).

        Values of another kind are returned unchanged, for :meth:`validate` to reject.
        """
        def number(item: Any) -> bool:
            return isinstance(item, (int, float)) and not isinstance(item, bool)

        if isinstance(self.default, float) and number(value):
            return float(value)
        if isinstance(self.default, list) and isinstance(value, (list, tuple)):
            if self.default and all(isinstance(d, float) for d in self.default) and all(number(v) for v in value):
                return [float(v) for v in value]
            return list(value)
        return value

    def accept(self, value: Any) -> ParamValue:
        """``value`` coerced and validated; raises :class:`ConfigError` with the reason."""
        coerced = self.coerce(value)
        reason = self.validate(coerced)
        if reason is not None:
            raise ConfigError(reason)
        return coerced


def resolve(specs: Sequence[ParamSpec], overrides: Mapping[str, Any] | None = None) -> dict[str, ParamValue]:
    """Defaults of ``specs`` with ``overrides`` applied and validated.

    Raises :class:`ConfigError` on an unknown name or an invalid value, with the
    same reason a node would give.
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, ParamValue] = {spec.name: spec.default for spec in specs}
    for name, raw in (overrides or {}).items():
        if name not in by_name:
            raise ConfigError(f'unknown parameter {name!r}{suggestion(name, by_name)}')
        values[name] = by_name[name].accept(raw)
    return values


def suggestion(name: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for a mistyped name, or ''."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f' (did you mean {close[0]!r}?)' if close else ''


TIMING_MODES = ('lockstep', 'realtime')


def timing_specs() -> tuple[ParamSpec, ...]:
    """Timing parameters every loop node declares (they must agree; the nodes check the mode).

    ``lockstep``: every node advances when its inputs for the step have arrived (deterministic,
    the default); ``realtime``: the numerical node and the rig tick on wall-clock timers and
    every node acts on the newest inputs it holds (what a real rig needs).
    """
    return (
        ParamSpec('timing.mode', 'lockstep',
                  'lockstep: each step waits for its inputs (deterministic); realtime: wall-clock timers, '
                  'newest inputs held', choices=TIMING_MODES),
        ParamSpec('timing.max_overrun_fraction', 0.05,
                  'Realtime: abort when more than this fraction of the periods overran (judged after the first second)',
                  minimum=0.0, maximum=1.0),
        ParamSpec('timing.max_input_age', 0.5,
                  'Realtime: abort when the newest sample of an input is older than this (a stalled node)', 's',
                  minimum=0.0, exclusive_minimum=True),
        ParamSpec('timing.report_interval', 1.0, 'Publish this node\'s timing figures this often', 's',
                  minimum=0.0, exclusive_minimum=True),
        reliability_spec(),
    )


def clock_specs() -> tuple[ParamSpec, ...]:
    """What the clock thread asks of the OS in real time (:mod:`rtht_common.scheduler`; the numerical
    node's, which also drives the composed loop). Each is optional; a refusal is one warning line."""
    return (
        ParamSpec('timing.priority', 0, 'Realtime: SCHED_FIFO priority of the clock thread (1-99; 0: the normal '
                  'scheduler). Needs CAP_SYS_NICE or an rtprio limit; refused, the test runs on with a warning',
                  minimum=0, maximum=99, integer=True),
        ParamSpec('timing.cpu', -1, 'Realtime: pin the clock thread to this core (-1: any core)',
                  minimum=-1, maximum=1023, integer=True),
        ParamSpec('timing.spin', 0.0002, 'Realtime: the clock thread sleeps until this long before each deadline, '
                  'then spins to it (a sleep overshoots by 50-100 us; a spin costs that much of a core each period; '
                  'at most a fifth of the period is spun). rtht run --link --composed at a timing.priority of 2 or '
                  'more sets it to 0 unless it is set',
                  's', minimum=0.0, maximum=0.01),
        ParamSpec('timing.lock_memory', False, 'Realtime: lock the process memory (mlockall) so that no page '
                  'fault delays a period; refused, the test runs on with a warning'),
    )


def reaction_specs() -> tuple[ParamSpec, ...]:
    """What a node that reacts to its inputs (transfer, rig_sim, passivity, link) asks of the OS in real time,
    when it runs in a process of its own: the priority of the thread that runs its executor, so that a
    sample's callback is not queued behind the other processes' threads on a busy host."""
    return (
        ParamSpec('timing.priority', 0, 'Realtime, in a process of its own: SCHED_FIFO priority of the thread that '
                  'runs this node\'s executor (its input callbacks; 1-99, 0: the normal scheduler). Needs '
                  'CAP_SYS_NICE or an rtprio limit; refused, the test runs on with a warning. Granted, the '
                  'middleware\'s receive and event threads of the process get it too. rtht run --link --composed '
                  'sets it one below numerical.timing.priority unless it is set',
                  minimum=0, maximum=99, integer=True),
    )


def record_spec() -> ParamSpec:
    """Where a loop node writes the samples it publishes: its part of the test's bag
    (:mod:`rtht_common.bagfile`)."""
    return ParamSpec('record.part', '', 'Directory of this node\'s part of the test\'s bag: every sample it publishes '
                     'on a loop topic is written there as it is made (a rosbag2 sqlite3 bag, committed every second; '
                     'rtht run merges the parts into one bag). Empty: it writes none (a recorder subscribed to its '
                     'topics records them). Composed: the numerical node\'s names the part of the whole loop')


def reliability_spec() -> ParamSpec:
    """QoS reliability of the loop topics (every loop node and the recorder: they must agree)."""
    return ParamSpec('qos.reliability', 'reliable',
                     'Loop topics: reliable (every sample, resent when lost; lockstep needs it) or best_effort '
                     '(realtime over a lossy link: a lost sample is gone, the newest one holds)',
                     choices=('reliable', 'best_effort'))


def rate_spec() -> ParamSpec:
    """The loop rate, declared by every loop node (they must agree; the nodes check)."""
    return ParamSpec(
        'rate', 1000.0, 'Loop rate of the hybrid test (samples per second)', 'Hz',
        minimum=0.0, exclusive_minimum=True, maximum=100000.0,
    )


def safety_specs() -> tuple[ParamSpec, ...]:
    """Watchdog and bad-input parameters of the nodes that react to inputs (transfer, rig_sim, passivity)."""
    return (
        ParamSpec('watchdog.periods', 5000, 'Abort (and hold safe) when no input arrived for this many loop periods '
                  'of wall time once the test runs, in either timing mode (0 = off)', minimum=0, integer=True),
        ParamSpec('bad_input.max_consecutive', 10, 'Realtime: abort when more than this many samples in a row of '
                  'one input are refused (non-finite, repeated, out of order); lockstep aborts on the first',
                  minimum=0, integer=True),
    )
