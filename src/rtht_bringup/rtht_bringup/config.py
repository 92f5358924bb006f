"""Configuration of a whole test: params files and ``--set`` options, read and validated (pure).

A graph configuration maps node names (``numerical``, ``transfer``, ``rig_sim``,
``passivity``, ``recorder``) to parameter overrides. It is read from a ROS params
file -- the same YAML ``--params-file`` takes, nested keys meaning dotted names and
``/**`` applying to every node -- and from ``--set NODE.PARAM=VALUE`` options
(``NODE`` ``*`` means every node that has the parameter).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from rtht_analysis.graph import LOOP_NODES, GraphConfig, resolve_graph
from rtht_bringup import recorder_params
from rtht_common.errors import ConfigError, yaml_error_text
from rtht_common.params import ParamSpec, suggestion
from rtht_common.yaml_text import line_of
from rtht_common.yaml_text import load as load_yaml
from rtht_view import params as view_params

#: Every node of a test: the loop nodes, the recorder and the live view (``rtht run --view``).
ALL_NODES: dict[str, tuple[ParamSpec, ...]] = {**LOOP_NODES, 'recorder': recorder_params.PARAMETERS,
                                               'view': view_params.PARAMETERS}
#: Nodes that watch the test rather than take part: a wildcard (``*``, ``/**``) does not reach them, and
#: their ``rate`` (the view's: how often it sends) is not the loop rate.
OBSERVERS = ('view',)
#: The nodes that take part in the test (whose rates must agree).
TEST_NODES: dict[str, tuple[ParamSpec, ...]] = {node: specs for node, specs in ALL_NODES.items()
                                                if node not in OBSERVERS}


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            _flatten(name, value, out)
        else:
            out[name] = value


def _section_targets(where: str, key: Any, node_specs: Mapping[str, tuple[ParamSpec, ...]]) -> list[str]:
    node = str(key).rstrip('/').split('/')[-1]
    if node in ('**', '*'):
        return [name for name in node_specs if name not in OBSERVERS]
    if node not in node_specs:
        raise ConfigError(f'{where}: unknown node {node!r}{suggestion(node, node_specs)} '
                          f'(known: {", ".join(node_specs)})')
    return [node]


def _assign(config: GraphConfig, where: str, nodes: list[str], name: str, raw: Any,
            node_specs: Mapping[str, tuple[ParamSpec, ...]], *, wildcard: bool) -> None:
    """Coerce and validate ``raw`` for ``name`` on ``nodes`` (every node that has it for a wildcard)."""
    owners = [n for n in nodes if any(spec.name == name for spec in node_specs[n])]
    if not owners:
        known = {spec.name for n in nodes for spec in node_specs[n]}
        scope = 'no node has' if wildcard else f'{nodes[0]} has no'
        raise ConfigError(f'{where}: {scope} parameter {name!r}{suggestion(name, known)}')
    for node in owners:
        spec = next(spec for spec in node_specs[node] if spec.name == name)
        try:
            config.setdefault(node, {})[name] = spec.accept(raw)
        except ConfigError as error:
            raise ConfigError(f'{where}: {node}.{error}') from error


def read_params_file(path: Path, node_specs: Mapping[str, tuple[ParamSpec, ...]]) -> GraphConfig:
    """Overrides of a ROS params file, by node name (namespaces are ignored), coerced and validated.

    Every key must name a parameter of its node (or, in a ``/**`` section, of some node);
    an error names the file and line (``path:line:``), the key and the reason. Numbers are read as
    ROS reads them (``1e3``, ``1.4e6`` are doubles; :mod:`rtht_common.yaml_text`).
    """
    try:
        text = Path(path).read_text()
        document = load_yaml(text) or {}
    except OSError as error:
        raise ConfigError(f'cannot read params file {path}: {error.strerror or error}') from error
    except yaml.YAMLError as error:
        raise ConfigError(f'{path}: not valid YAML: {yaml_error_text(error)}') from error
    if not isinstance(document, Mapping):
        raise ConfigError(f'{path}: a params file maps node names to ros__parameters, got {type(document).__name__}')
    config: GraphConfig = {}
    for key, section in document.items():
        if not isinstance(section, Mapping) or 'ros__parameters' not in section:
            raise ConfigError(f'{path}: section {key!r} has no ros__parameters')
        parameters = section['ros__parameters'] or {}
        if not isinstance(parameters, Mapping):
            raise ConfigError(f'{path}: {key}: ros__parameters must map parameter names to values, '
                              f'got {parameters!r}')
        flat: dict[str, Any] = {}
        _flatten('', parameters, flat)
        targets = _section_targets(str(path), key, node_specs)
        wildcard = len(targets) > 1
        for name, value in flat.items():
            line = line_of(text, [key, 'ros__parameters', name])
            _assign(config, f'{path}:{line}: {key}' if line else f'{path}: {key}', targets, name, value,
                    node_specs, wildcard=wildcard)
    return config


def parse_value(text: str) -> Any:
    """A ``--set`` value as YAML (``1``, ``0.5``, ``1e3``, ``true``, ``[1, 2]``, ``servo``), numbers read as
    in a params file (:mod:`rtht_common.yaml_text`)."""
    try:
        return load_yaml(text)
    except yaml.YAMLError:
        return text


def apply_sets(config: GraphConfig, sets: Iterable[str],
               node_specs: Mapping[str, tuple[ParamSpec, ...]]) -> GraphConfig:
    """Apply ``NODE.PARAM=VALUE`` assignments to a copy of ``config``, coerced and validated."""
    result: GraphConfig = {node: dict(values) for node, values in config.items()}
    for item in sets:
        target, sep, raw = item.partition('=')
        node, dot, name = target.partition('.')
        if not sep or not dot or not name:
            raise ConfigError(f'--set expects NODE.PARAM=VALUE, got {item!r}')
        nodes = _section_targets(f'--set {item}', node, node_specs)
        _assign(result, f'--set {item}', nodes, name, parse_value(raw), node_specs, wildcard=len(nodes) > 1)
    return result


def shared_params(name: str) -> Path:
    """A params file installed with ``rtht_bringup`` (its ``config/`` folder), e.g. ``rig_calibrated.yaml``."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('rtht_bringup')) / 'config' / name


def load_config(params: Path | Sequence[Path] | None, sets: Sequence[str], *, link: bool = False) -> GraphConfig:
    """Graph config from params files (later ones win) and ``--set`` items, every value validated.

    Returns the overrides by node, each coerced to its declared type (so a node never
    sees ``25`` for a double parameter). ``link``: the test runs the link node, whose
    parameters are then checked against the loop rate too. Raises :class:`ConfigError`
    with one line naming the file or option, the key and the reason, before anything starts.
    """
    files = [params] if isinstance(params, Path) else list(params or [])
    config: GraphConfig = {}
    for path in files:
        for node, values in read_params_file(path, ALL_NODES).items():
            config.setdefault(node, {}).update(values)
    config = apply_sets(config, sets, ALL_NODES)
    resolve_graph(config, TEST_NODES, link=link)
    return config


def run_values(bag: Path, params: Sequence[Path] | None = None) -> dict[str, dict[str, Any]]:
    """Resolved loop parameters of a recorded run: ``params`` files, else the ``params.yaml``
    ``rtht run`` left beside the bag.

    Without either, the emulated response and every figure that depends on the parameters
    would silently be those of the defaults, so that is an error.
    """
    beside = Path(bag).parent / 'params.yaml'
    if not params and not beside.exists():
        raise ConfigError(f'{beside} not found: the parameters of the run are needed to analyse it; '
                          'pass them with --params FILE (the params file the run used)')
    return resolve_graph(load_config(list(params or [beside]), []))


def write_params_file(path: Path, config: GraphConfig, *, header: str = '') -> None:
    """Write ``config`` as a ROS params file (flat dotted names), ``header`` as comment lines first.

    Sections are keyed ``/**/NODE`` so that they apply in any namespace
    (``-r __ns:=/rig1``).
    """
    document = {f'/**/{node}': {'ros__parameters': dict(values)} for node, values in config.items() if values}
    comments = ''.join(f'# {line}'.rstrip() + '\n' for line in header.splitlines())
    Path(path).write_text(comments + yaml.safe_dump(document, sort_keys=True))
