"""ROS parameters declared from :class:`~rtht_common.params.ParamSpec`: descriptors, validation, type hints."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from rtht_common.errors import ConfigError
from rtht_common.params import ParamSpec


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of a spec: description with unit, range, choices, read-only.

    A ROS range is closed on both ends, so it is set only for such bounds; every
    constraint (one-sided or open bounds like ``b >= 0`` or ``rate > 0`` included) is
    also spelled out in ``additional_constraints``, which ``ros2 param describe`` shows.
    """
    descriptor = ParameterDescriptor(
        name=spec.name,
        description=spec.full_description(),
        read_only=spec.read_only,
    )
    constraint = spec.constraint_text()
    if constraint:
        descriptor.additional_constraints = f'{spec.name} {constraint}' if not spec.choices else constraint
        if spec.unit and not spec.choices:
            descriptor.additional_constraints += f' {spec.unit}'
    bounded = (spec.minimum is not None and spec.maximum is not None
               and not spec.exclusive_minimum and not isinstance(spec.default, (bool, str, list)))
    if bounded:
        assert spec.minimum is not None and spec.maximum is not None
        if spec.integer:
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)]
    return descriptor


class ParameterNode(Node):
    """A node whose parameters come from specs; a wrongly typed value is refused with a hint.

    rclpy checks the type against the descriptor before any callback runs and answers
    ``Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'``; ROS stays
    type-strict here, but the reason says how to write the value (``25.0``).
    """

    parameter_specs: dict[str, ParamSpec]

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        result = super().set_parameters_atomically(parameter_list)
        specs = getattr(self, 'parameter_specs', {})
        if not result.successful and result.reason.startswith('Wrong parameter type'):
            for parameter in parameter_list:
                spec = specs.get(parameter.name)
                declared = self._descriptors.get(parameter.name)
                if spec is not None and declared is not None and parameter.type_.value != declared.type:
                    result.reason = spec.type_hint(parameter.value)
                    break
        return result


def command_line_parameters(node: Node, argv: Sequence[str] | None = None) -> list[str]:
    """Names given to ``node`` with ``-p NAME:=VALUE`` (or ``-p NODE:NAME:=VALUE`` for it) in the
    ``--ros-args`` of ``argv`` (default: this process's command line, what ``ros2 run`` passed). A
    params file is not read here: a ``/**`` section may hold keys meant for other nodes, as ROS
    allows, and ``rtht run`` checks its files itself."""
    import sys

    arguments = list(sys.argv if argv is None else argv)
    names: list[str] = []
    in_ros = False
    index = 0
    while index < len(arguments):
        token = arguments[index]
        if token == '--ros-args':
            in_ros = True
        elif token == '--':
            in_ros = False
        elif in_ros and token in ('-p', '--param') and index + 1 < len(arguments):
            assignment = arguments[index + 1].partition(':=')[0]
            target, _, name = assignment.rpartition(':')
            if not target or target.lstrip('/').split('/')[-1] == node.get_name():
                names.append(name)
            index += 1
        index += 1
    return names


def declare_parameters(
    node: Node,
    specs: Sequence[ParamSpec],
    *,
    on_change: Callable[[dict[str, Any]], None] | None = None,
    check_all: Callable[[dict[str, Any]], str | None] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` with descriptors and validation; return the values.

    The validating callback is registered before declaring, so an invalid override
    given at start-up is rejected with the spec's reason (the node then fails to
    start and says why). It answers ``successful=True`` for parameters it does not
    own. ``on_change`` runs in the post-set callback (registered after the declarations) with ``{name: value}`` of the
    accepted changes of owned parameters.
    """
    by_name = {spec.name: spec for spec in specs}
    if isinstance(node, ParameterNode):
        node.parameter_specs = by_name

    current: dict[str, Any] = {}

    def validate(parameters: list[Parameter]) -> SetParametersResult:
        proposed = dict(current)
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            if spec is None:
                continue
            reason = spec.validate(parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            proposed[spec.name] = spec.coerce(parameter.value)
        if check_all is not None and len(proposed) == len(by_name):
            reason = check_all(proposed)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        current.update(proposed)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            parameter = node.declare_parameter(spec.name, spec.default, _descriptor(spec))
        except InvalidParameterTypeException as error:
            override = node._parameter_overrides.get(spec.name)  # what -p or the params file gave
            value = override.value if override is not None else error
            raise ConfigError(f'{node.get_name()}: {spec.type_hint(value)}') from error
        except InvalidParameterValueException as error:
            override = node._parameter_overrides.get(spec.name)
            reason = spec.validate(override.value) if override is not None else None
            raise ConfigError(f'{node.get_name()}: {reason or error}') from error
        values[spec.name] = spec.coerce(parameter.value)
    unknown = sorted(name for name in command_line_parameters(node) if not node.has_parameter(name))
    if unknown:
        from rtht_common.params import suggestion

        known = [name for name in by_name]
        listing = ', '.join(f'{name!r}{suggestion(name, known)}' for name in unknown)
        raise ConfigError(f'{node.get_name()}: unknown parameter {listing} given with -p '
                          f'(ros2 param list /{node.get_name()} lists them)')
    if check_all is not None:
        reason = check_all(values)
        if reason is not None:
            raise ConfigError(reason)
    # Registered after declaring: rclpy also calls post-set callbacks for the
    # declarations, before the node has built its core from ``values``.
    if on_change is not None:
        def post_set(parameters: list[Parameter]) -> None:
            changed = {p.name: p.value for p in parameters if p.name in by_name}
            if changed:
                on_change(changed)
        node.add_post_set_parameters_callback(post_set)
    return values
