"""The loop nodes of a hybrid test and their parameters, resolved and checked together (pure).

A graph configuration maps node names (``numerical``, ``transfer``, ``rig_sim``,
``passivity``) to parameter overrides; :func:`resolve_graph` gives every node's full,
validated values, as the nodes themselves would hold them. Reading params files and
``--set`` options is the command line's business (``rtht_bringup.config``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.errors import ConfigError
from rtht_common.params import ParamSpec, resolve
from rtht_link import config as link_config
from rtht_numerical import config as numerical_config
from rtht_passivity import config as passivity_config
from rtht_rig_sim import config as rig_config
from rtht_transfer import config as transfer_config

LOOP_NODES: dict[str, tuple[ParamSpec, ...]] = {
    'numerical': numerical_config.PARAMETERS,
    'transfer': transfer_config.PARAMETERS,
    'rig_sim': rig_config.PARAMETERS,
    'passivity': passivity_config.PARAMETERS,
    'link': link_config.PARAMETERS,
}

GraphConfig = dict[str, dict[str, Any]]


#: What the link takes from the numerical node unless its own section sets it.
LINK_INHERITS = ('rate', 'timing.mode', 'qos.reliability')


def with_link_defaults(config: GraphConfig) -> GraphConfig:
    """``config`` with the link's rate, timing mode and reliability those of the numerical node
    unless set for the link (the link is inserted into an existing test, ``rtht run --link``)."""
    numerical, link = config.get('numerical', {}), dict(config.get('link', {}))
    for name in LINK_INHERITS:
        if name in numerical and name not in link:
            link[name] = numerical[name]
    return {**config, 'link': link} if link or 'link' in config else dict(config)


def resolve_graph(config: GraphConfig, node_specs: Mapping[str, tuple[ParamSpec, ...]] = LOOP_NODES, *,
                  link: bool = False) -> dict[str, dict[str, Any]]:
    """Validated full parameter values of every node; raises ConfigError with the node name.

    ``link``: the test runs the link node, so its cross-parameter check (whole-sample delays
    at the loop rate) applies too; a test without it must not be refused for the unused
    link's defaults (``*.rate=200`` against the default 3 ms retransmit delay).
    """
    resolved = {}
    config = with_link_defaults(config)
    for node, specs in node_specs.items():
        try:
            resolved[node] = resolve(specs, config.get(node, {}))
        except ConfigError as error:
            raise ConfigError(f'{node}: {error}') from error
    checks = {**({'link': link_config.check} if link else {}), 'rig_sim': rig_config.check}
    for node, check in checks.items():
        reason = check(resolved[node]) if node in resolved else None
        if reason is not None:
            raise ConfigError(f'{node}: {reason}')
    for node, values in resolved.items():
        if values.get('qos.reliability') == 'best_effort' and values.get('timing.mode') != 'realtime':
            raise ConfigError(f'{node}: qos.reliability best_effort needs timing.mode realtime (in lockstep a lost '
                              'sample stalls the loop)')
    rates = {node: values['rate'] for node, values in resolved.items() if 'rate' in values}
    if len(set(rates.values())) > 1:
        listing = ', '.join(f'{node}={rate:g} Hz' for node, rate in rates.items())
        raise ConfigError(f'the loop nodes must run at one rate; got {listing} (set *.rate=...)')
    return resolved
