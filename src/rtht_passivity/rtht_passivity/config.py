"""Parameters of the ``passivity`` node and the core they build (pure, no rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.params import ParamSpec, rate_spec, reaction_specs, record_spec, safety_specs, timing_specs
from rtht_passivity.observer import PassivityController

PARAMETERS: tuple[ParamSpec, ...] = (
    rate_spec(),
    *timing_specs(),
    record_spec(),
    *safety_specs(),
    *reaction_specs(),
    ParamSpec('b', 1.0, 'Passivity controller gain b: c_D = b delta_e for delta_e > 0 (paper 2.1)',
              'N s/(J m)', minimum=0.0, read_only=False),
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


def build_core(values: Mapping[str, Any]) -> PassivityController:
    """The passivity controller of a resolved parameter set."""
    return PassivityController(rate=float(values['rate']), gain=float(values['b']),
                               enabled=bool(values['enabled']),
                               velocity_cutoff=float(values['velocity_cutoff']),
                               delta_e_limit=float(values['limits.delta_e']),
                               damper_rate_limit=float(values['limits.damper_rate']))
