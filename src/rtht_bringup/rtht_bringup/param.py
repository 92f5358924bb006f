"""``rtht param list|get|set|describe``: a running test's parameters from the PyPI install alone.

The same requests ``ros2 param`` sends (each node's ``list_parameters``, ``get_parameters``,
``describe_parameters`` and ``set_parameters`` services, through rclpy's
:class:`~rclpy.parameter_client.AsyncParameterClient`), with the same names and the same
output, so that ``ros2 param`` works the same where ROS 2 is installed. Beyond it: a value is
read as the parameter's declared type wants (``25`` and ``1e3`` for a double are 25.0 and
1000.0, :mod:`rtht_common.yaml_text`'s number rule), a misspelled node or parameter gets a
did-you-mean, and the exit code says what happened: 0 the request was done (a set took),
1 the node refused the set (its own reason is printed) or did not answer, 2 bad input (no such
node or parameter, a value that is not one).
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

EXIT_DONE, EXIT_REFUSED, EXIT_BAD_INPUT = 0, 1, 2

#: ``rcl_interfaces/msg/ParameterType`` codes and the names ``ros2 param describe`` gives them.
KINDS = {1: 'boolean', 2: 'integer', 3: 'double', 4: 'string', 5: 'byte array', 6: 'boolean array',
         7: 'integer array', 8: 'double array', 9: 'string array'}
#: How ``ros2 param get`` words a value of each kind.
VALUE_WORDS = {1: 'Boolean', 2: 'Integer', 3: 'Double', 4: 'String', 5: 'Byte array', 6: 'Boolean array',
               7: 'Integer array', 8: 'Double array', 9: 'String array'}


#: What argparse should take for a negative number, not an option: ``-1e3``, ``-2.5E-3``, ``-1_000``.
NEGATIVE_NUMBER = re.compile(r'^-(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$')


class BadInput(Exception):
    """What the user typed names nothing, or is no value of the parameter (exit 2)."""


class Refused(Exception):
    """The node refused, or did not answer (exit 1)."""


# -- pure: names and values ------------------------------------------------------------------

def node_path(name: str) -> str:
    """A node name as ``ros2 param`` takes it: ``passivity`` is ``/passivity``."""
    return name if name.startswith('/') else f'/{name}'


def did_you_mean(name: str, known: Sequence[str]) -> str:
    """`` (did you mean '/passivity'?)`` for a misspelled name, matched whole or by its last part."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    if not close:
        by_base = {entry.rsplit('/', 1)[-1]: entry for entry in known}
        close = [by_base[match] for match in difflib.get_close_matches(name.rsplit('/', 1)[-1], list(by_base), n=1)]
    return f' (did you mean {close[0]!r}?)' if close else ''


def value_for(kind: int, text: str) -> Any:
    """The value to send for ``text`` to a parameter declared of ``kind``.

    ``text`` is read as YAML, as ``ros2 param set`` reads it, with the toolkit's number rule
    (``1e3`` is a number); a number is then made the declared type where that loses nothing: a whole
    number for a double (``25`` -> 25.0), numbers for a double array. Anything else goes as typed,
    for the node to accept or refuse with its own reason ("abc" for a double: its type hint).
    """
    from rtht_common.yaml_text import load

    try:
        value = load(text)
    except Exception:  # noqa: BLE001 - not YAML: the text itself, as ros2 param sends it
        value = text
    if value is None:
        value = text

    def number(item: Any) -> bool:
        return isinstance(item, (int, float)) and not isinstance(item, bool)

    if kind == 3 and number(value):
        return float(value)
    if kind == 8 and isinstance(value, list) and all(number(item) for item in value):
        return [float(item) for item in value]
    if kind == 4 and not isinstance(value, str):
        return text  # a string parameter takes what was typed (``ros2 param set /x frame_id 12`` would send 12)
    return value


def format_value(kind: int, value: Any) -> str:
    """``Double value is: 25.0``, as ``ros2 param get`` prints it."""
    if kind == 0:
        return 'Parameter not set.'
    return f'{VALUE_WORDS.get(kind, "Parameter")} value is: {value}'


def format_descriptor(descriptor: Any) -> str:
    """A parameter's descriptor, as ``ros2 param describe`` prints it (its lines, in its order)."""
    lines = [f'Parameter name: {descriptor.name}', f'  Type: {KINDS.get(int(descriptor.type), "not set")}']
    if descriptor.description:
        lines.append(f'  Description: {descriptor.description}')
    lines.append('  Constraints:')
    if descriptor.read_only:
        lines.append('    Read only: true')
    ranges = [*descriptor.floating_point_range, *descriptor.integer_range]
    if ranges:
        lines += [f'    Min value: {ranges[0].from_value}', f'    Max value: {ranges[0].to_value}']
        if ranges[0].step:
            lines.append(f'    Step: {ranges[0].step}')
    if descriptor.additional_constraints:
        lines.append(f'    Additional constraints: {descriptor.additional_constraints}')
    return '\n'.join(lines)


# -- the requests ----------------------------------------------------------------------------

class Session:
    """One rclpy participant that finds nodes in the graph and calls their parameter services."""

    def __init__(self, *, timeout: float) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from rtht_common.discovery import fast_discovery_environment

        os.environ.update(fast_discovery_environment(os.environ))  # see a test rtht run started
        self.timeout = timeout
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context)
        self.node = rclpy.create_node(f'rtht_param_{os.getpid()}', context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def nodes(self, *, wanted: str | None = None) -> list[str]:
        """Full names of the graph's nodes (but this one): as soon as ``wanted`` is among them, else once
        the list has held still for half a second (a second while it lacks ``wanted``; at most ``timeout``)."""
        deadline = time.monotonic() + self.timeout
        names: list[str] = []
        still_since = time.monotonic()
        own = self.node.get_fully_qualified_name()
        while True:
            self.executor.spin_once(timeout_sec=0.05)
            current = sorted({f'{ns.rstrip("/")}/{name}' for name, ns in self.node.get_node_names_and_namespaces()}
                             - {own})
            if current != names:
                names, still_since = current, time.monotonic()
            now = time.monotonic()
            if (wanted is not None and wanted in names) or now > deadline or (
                    names and now - still_since > (0.5 if wanted is None else 1.0)):
                return names

    def client(self, name: str) -> Any:
        """A parameter client of node ``name``, its services ready; :class:`BadInput` when no such node runs."""
        from rclpy.parameter_client import AsyncParameterClient

        path = node_path(name)
        names = self.nodes(wanted=path)
        if path not in names:
            domain = os.environ.get('ROS_DOMAIN_ID', '0')
            if not names:
                raise BadInput(f'no node {path}: no node is running on ROS_DOMAIN_ID {domain} (is a test running? '
                               'rtht run starts one)')
            raise BadInput(f'no node {path} in the graph{did_you_mean(path, names)}; running: {", ".join(names)}')
        client = AsyncParameterClient(self.node, path)
        if not client.wait_for_services(timeout_sec=self.timeout):
            raise Refused(f'{path} offers no parameter services (within {self.timeout:g} s)')
        return client

    def call(self, future: Any, what: str) -> Any:
        """Spin until ``future`` is done; its result, or :class:`Refused` after ``timeout``."""
        self.executor.spin_until_future_complete(future, timeout_sec=self.timeout)
        if not future.done() or future.result() is None:
            raise Refused(f'{what}: no answer within {self.timeout:g} s')
        return future.result()

    def names(self, client: Any, path: str) -> list[str]:
        return sorted(self.call(client.list_parameters(), f'{path}: list_parameters').result.names)

    def descriptor(self, client: Any, path: str, name: str) -> Any:
        """The descriptor of ``name``; :class:`BadInput` (with a did-you-mean) when the node has no such one."""
        known = self.names(client, path)
        if name not in known:
            raise BadInput(f'{path} has no parameter {name!r}{did_you_mean(name, known)}')
        return self.call(client.describe_parameters([name]), f'{path}: describe_parameters').descriptors[0]


def _list(session: Session, args: argparse.Namespace) -> int:
    paths = [node_path(args.node)] if args.node else session.nodes()
    if not paths:
        raise BadInput(f'no node is running on ROS_DOMAIN_ID {os.environ.get("ROS_DOMAIN_ID", "0")} '
                       '(is a test running? rtht run starts one)')
    for path in paths:
        try:
            client = session.client(path)
            names = session.names(client, path)
        except Refused:
            if args.node:
                raise
            continue  # a node without parameter services (``ros2 param list`` leaves it out too)
        print(f'{path}:')
        for name in names:
            print(f'  {name}')
    return EXIT_DONE


def _get(session: Session, args: argparse.Namespace) -> int:
    from rclpy.parameter import parameter_value_to_python

    path = node_path(args.node)
    client = session.client(path)
    session.descriptor(client, path, args.name)
    value = session.call(client.get_parameters([args.name]), f'{path}: get_parameters').values[0]
    print(format_value(int(value.type), parameter_value_to_python(value)))
    return EXIT_DONE


def _describe(session: Session, args: argparse.Namespace) -> int:
    path = node_path(args.node)
    client = session.client(path)
    print(format_descriptor(session.descriptor(client, path, args.name)))
    return EXIT_DONE


def _set(session: Session, args: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    path = node_path(args.node)
    client = session.client(path)
    descriptor = session.descriptor(client, path, args.name)
    value = value_for(int(descriptor.type), args.value)
    try:
        request = Parameter(args.name, value=value)
    except TypeError as error:
        raise BadInput(f'{args.value!r} is not a ROS parameter value ({error})') from error
    result = session.call(client.set_parameters([request]), f'{path}: set_parameters').results[0]
    if not result.successful:
        print(f'Setting parameter failed: {result.reason}')
        return EXIT_REFUSED
    print('Set parameter successful')
    return EXIT_DONE


COMMANDS: dict[str, Callable[[Session, argparse.Namespace], int]] = {
    'list': _list, 'get': _get, 'set': _set, 'describe': _describe}


def add_parser(sub: Any) -> None:
    """``rtht param`` and its four verbs, as ``ros2 param`` spells them."""
    param = sub.add_parser('param', help="a running test's parameters: list, get, set, describe (ros2 param's "
                                         'services, no ROS install needed)')
    verbs = param.add_subparsers(dest='verb', required=True)
    listing = verbs.add_parser('list', help='the parameter names of a node, or of every node')
    listing.add_argument('node', nargs='?', help='node name, e.g. /passivity (default: every node)')
    for verb, text in (('get', 'the value of a parameter'), ('describe', 'type, description and constraints'),
                       ('set', 'set a parameter (exit 0: it took, 1: the node refused, 2: bad input)')):
        parser = verbs.add_parser(verb, help=text)
        parser.add_argument('node', help='node name, e.g. /passivity')
        parser.add_argument('name', help='parameter name, e.g. b')
        if verb == 'set':
            parser.add_argument('value', help='the value, as YAML (25.0, 1e3, -2.5E-3, true, [1.0, 2.0], servo)')
            # argparse takes -1.5 for a value but -1e3 for an option: a number in any spelling is a value
            parser._negative_number_matcher = NEGATIVE_NUMBER  # noqa: SLF001
    for parser in verbs.choices.values():
        parser.add_argument('--timeout', type=float, default=5.0, metavar='S',
                            help='how long to wait for the node and its answers (default 5 s)')
    param.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Run ``rtht param VERB``; its exit code."""
    session = Session(timeout=args.timeout)
    try:
        return COMMANDS[args.verb](session, args)
    except BadInput as error:
        print(f'rtht param {args.verb}: {error}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except Refused as error:
        print(f'rtht param {args.verb}: {error}', file=sys.stderr)
        return EXIT_REFUSED
    finally:
        session.close()
