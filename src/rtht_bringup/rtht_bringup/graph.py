"""Configuration of a whole test graph: per-node parameter overrides (pure).

A graph configuration maps node names (``numerical``, ``transfer``, ``rig_sim``,
``passivity``, ``recorder``) to parameter overrides. It is read from a ROS params
file -- the same YAML ``--params-file`` takes, nested keys meaning dotted names and
``/**`` applying to every node -- and from ``--set NODE.PARAM=VALUE`` options
(``NODE`` ``*`` means every node that has the parameter).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from rtht_common.errors import ConfigError
from rtht_common.params import ParamSpec, resolve
from rtht_numerical import config as numerical_config
from rtht_passivity import config as passivity_config
from rtht_rig_sim import config as rig_config
from rtht_transfer import config as transfer_config

LOOP_NODES: dict[str, tuple[ParamSpec, ...]] = {
    'numerical': numerical_config.PARAMETERS,
    'transfer': transfer_config.PARAMETERS,
    'rig_sim': rig_config.PARAMETERS,
    'passivity': passivity_config.PARAMETERS,
}

GraphConfig = dict[str, dict[str, Any]]


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            _flatten(name, value, out)
        else:
            out[name] = value


def read_params_file(path: Path, node_specs: Mapping[str, tuple[ParamSpec, ...]]) -> GraphConfig:
    """Overrides of a ROS params file, by node name (namespaces are ignored)."""
    try:
        document = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError(f'cannot read params file {path}: {error}') from error
    if not isinstance(document, Mapping):
        raise ConfigError(f'{path}: a params file maps node names to ros__parameters')
    config: GraphConfig = {}
    for key, section in document.items():
        if not isinstance(section, Mapping) or 'ros__parameters' not in section:
            raise ConfigError(f'{path}: section {key!r} has no ros__parameters')
        flat: dict[str, Any] = {}
        _flatten('', section['ros__parameters'] or {}, flat)
        node = str(key).rstrip('/').split('/')[-1]
        targets = list(node_specs) if node in ('**', '*') else [node]
        for target in targets:
            if target not in node_specs:
                raise ConfigError(f'{path}: unknown node {node!r} (known: {", ".join(node_specs)})')
            names = {spec.name for spec in node_specs[target]}
            for name, value in flat.items():
                if node in ('**', '*') and name not in names:
                    continue
                config.setdefault(target, {})[name] = value
    return config


def parse_value(text: str) -> Any:
    """A ``--set`` value as YAML (``1``, ``0.5``, ``true``, ``[1, 2]``, ``servo``)."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def apply_sets(config: GraphConfig, sets: Iterable[str],
               node_specs: Mapping[str, tuple[ParamSpec, ...]]) -> GraphConfig:
    """Apply ``NODE.PARAM=VALUE`` assignments to a copy of ``config``."""
    result: GraphConfig = {node: dict(values) for node, values in config.items()}
    for item in sets:
        target, sep, raw = item.partition('=')
        node, dot, name = target.partition('.')
        if not sep or not dot or not name:
            raise ConfigError(f'--set expects NODE.PARAM=VALUE, got {item!r}')
        value = parse_value(raw)
        nodes = [n for n in node_specs if any(s.name == name for s in node_specs[n])] if node == '*' else [node]
        if not nodes:
            raise ConfigError(f'--set {item!r}: no node has a parameter {name!r}')
        for each in nodes:
            if each not in node_specs:
                raise ConfigError(f'--set {item!r}: unknown node {each!r} (known: {", ".join(node_specs)})')
            result.setdefault(each, {})[name] = value
    return result


def resolve_graph(config: GraphConfig, node_specs: Mapping[str, tuple[ParamSpec, ...]]) -> dict[str, dict[str, Any]]:
    """Validated full parameter values of every node; raises ConfigError with the node name."""
    resolved = {}
    for node, specs in node_specs.items():
        try:
            resolved[node] = resolve(specs, config.get(node, {}))
        except ConfigError as error:
            raise ConfigError(f'{node}: {error}') from error
    rates = {node: values['rate'] for node, values in resolved.items() if 'rate' in values}
    if len(set(rates.values())) > 1:
        listing = ', '.join(f'{node}={rate:g} Hz' for node, rate in rates.items())
        raise ConfigError(f'the loop nodes must run at one rate; got {listing} (set *.rate=...)')
    return resolved


def write_params_file(path: Path, config: GraphConfig) -> None:
    """Write ``config`` as a ROS params file (flat dotted names).

    Sections are keyed ``/**/NODE`` so that they apply in any namespace
    (``-r __ns:=/rig1``).
    """
    document = {f'/**/{node}': {'ros__parameters': dict(values)} for node, values in config.items() if values}
    Path(path).write_text(yaml.safe_dump(document, sort_keys=True))
