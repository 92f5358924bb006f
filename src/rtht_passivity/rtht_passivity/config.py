"""Parameters of the ``passivity`` node and the core they build (pure, no rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.params import ParamSpec, rate_spec, reaction_specs, record_spec, safety_specs, timing_specs
from rtht_passivity.observer import PassivityController, TimeDomainPassivity

#: The damper laws: the paper's variable damper ``c_D = b delta_e`` (section 2.1), or time-domain
#: passivity (Hannaford and Ryu 2002, :class:`rtht_passivity.observer.TimeDomainPassivity`).
METHODS = ('paper', 'po_pc')

PARAMETERS: tuple[ParamSpec, ...] = (
    rate_spec(),
    *timing_specs(),
    record_spec(),
    *safety_specs(),
    *reaction_specs(),
    ParamSpec('method', 'paper', 'Damper law: paper (c_D = b delta_e, section 2.1) or po_pc (time-domain passivity, '
              'Hannaford and Ryu 2002: c_D = delta_e / (dT v_N^2) beyond po_pc.dead_band; no gain, b ignored)',
              choices=METHODS),
    ParamSpec('b', 1.0, 'Passivity controller gain b: c_D = b delta_e for delta_e > 0 (paper 2.1); ignored '
              'under method po_pc', 'N s/(J m)', minimum=0.0, read_only=False),
    ParamSpec('po_pc.dead_band', 1e-4, 'PO/PC: delta_e it leaves alone (numerical noise of the observer)', 'J',
              minimum=0.0),
    ParamSpec('po_pc.max_rate', 20000.0, 'PO/PC: clip of its damper where v_N is near zero (the rest of delta_e is '
              'carried to the next step); must not exceed limits.damper_rate', 'N s/m', minimum=0.0,
              exclusive_minimum=True),
    ParamSpec('enabled', True, 'Passivity control on (c_D = b delta_e) or off (c_D = 0; energies still observed)',
              read_only=False),
    ParamSpec('velocity_cutoff', 0.0,
              'Low-pass cut-off of the encoder differentiation for x_P dot (0 = backward difference only)',
              'Hz', minimum=0.0),
    ParamSpec('limits.delta_e', 100.0, 'Hybrid-test limit: abort when delta_e = e_P - e_N exceeds this', 'J',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('limits.damper_rate', 100000.0, 'Hybrid-test limit: abort when c_D would exceed this', 'N s/m',
              minimum=0.0, exclusive_minimum=True),
)


def build_core(values: Mapping[str, Any]) -> PassivityController | TimeDomainPassivity:
    """The passivity controller of a resolved parameter set (its ``method``)."""
    if values['method'] == 'po_pc':
        return TimeDomainPassivity(rate=float(values['rate']), dead_band=float(values['po_pc.dead_band']),
                                   max_rate=float(values['po_pc.max_rate']), gain=float(values['b']),
                                   enabled=bool(values['enabled']),
                                   velocity_cutoff=float(values['velocity_cutoff']),
                                   delta_e_limit=float(values['limits.delta_e']),
                                   damper_rate_limit=float(values['limits.damper_rate']))
    return PassivityController(rate=float(values['rate']), gain=float(values['b']),
                               enabled=bool(values['enabled']),
                               velocity_cutoff=float(values['velocity_cutoff']),
                               delta_e_limit=float(values['limits.delta_e']),
                               damper_rate_limit=float(values['limits.damper_rate']))
