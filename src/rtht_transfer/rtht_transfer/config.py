"""Parameters of the ``transfer`` node and the transfer system they build (pure, no rclpy).

Every compensator parameter can be changed while a test runs (``ros2 param set``):
the changed compensator is rebuilt, warmed on the recent samples and handed over
bumplessly.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.params import ParamSpec, rate_spec, reaction_specs, record_spec, safety_specs, timing_specs
from rtht_transfer.adaptive import AdaptiveCompensator
from rtht_transfer.compensator import NAMES, PositionCompensator, TransferSystem
from rtht_transfer.controller import BENCHMARK_FEEDBACK, BENCHMARK_PREFILTER, FeedbackController
from rtht_transfer.friction import FrictionCompensator
from rtht_transfer.inverse_model import InverseModelCompensator, design_inverse
from rtht_transfer.limiter import CommandLimiter


def _nonempty(value: Any) -> str | None:
    if len(value) < 1:
        return f'must list at least one coefficient (highest power of s first), got {list(value)!r}'
    return None


def _length(expected: int, form: str) -> Any:
    def check(value: Any) -> str | None:
        if len(value) != expected:
            return f'must be {form} ({expected} number{"s" if expected > 1 else ""}), got {list(value)!r}'
        return None
    return check


PARAMETERS: tuple[ParamSpec, ...] = (
    rate_spec(),
    *timing_specs(),
    record_spec(),
    *safety_specs(),
    *reaction_specs(),
    ParamSpec('limits.displacement', 0.05, 'Stroke: no command beyond +/- this (the rig\'s limits.displacement)',
              'm', minimum=0.0, exclusive_minimum=True),
    ParamSpec('limits.velocity', 4.7, 'Speed: no command moves faster than this from the previous one, from '
              'rest on (paper Table 1)', 'm/s', minimum=0.0, exclusive_minimum=True),
    ParamSpec('limits.max_clamped_steps', 50, 'Abort when more than this many commands are clamped within one '
              'second (the test has left the rig\'s envelope)', minimum=1, integer=True),
    ParamSpec('compensator', 'none', 'Position compensator (bumpless switch at run time)', choices=NAMES,
              read_only=False),
    ParamSpec('switch_time_constant', 0.05,
              'Time constant of the bumpless hand-over between compensators', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('friction_compensation.enabled', False,
              'Add the Coulomb friction feed-forward force f_C sign(x_P dot) (paper 2.2)', read_only=False),
    ParamSpec('friction_compensation.coulomb', 0.0, 'Coulomb friction force f_C to cancel', 'N',
              minimum=0.0, read_only=False),
    ParamSpec('friction_compensation.velocity_threshold', 0.0005,
              'Below this |x_P dot| the demand velocity decides the sign, through a linear ramp', 'm/s',
              minimum=0.0, exclusive_minimum=True, read_only=False),
    ParamSpec('polynomial.order', 2, 'Order of the polynomial extrapolation (Horiuchi)', minimum=1, maximum=3,
              integer=True, read_only=False),
    ParamSpec('polynomial.delay', 0.003, 'Delay compensated by the extrapolation (any real value)', 's',
              minimum=0.0, maximum=0.1, read_only=False),
    ParamSpec('inverse_model.numerator', [72590.0], 'b0 of the actuator model G(s) = b0/(s^2 + a1 s + a0)',
              '1/s^2', read_only=False, check=_length(1, '[b0]')),
    ParamSpec('inverse_model.denominator', [1.0, 223.8, 61660.0], 'Denominator [1, a1, a0] of G(s) (paper 2.3)',
              read_only=False, check=_length(3, '[1, a1, a0]')),
    ParamSpec('inverse_model.pole_factor', 10.0, 'How many times faster the added conjugate poles are',
              minimum=1.0, exclusive_minimum=True, read_only=False),
    ParamSpec('controller.feedback.numerator', list(BENCHMARK_FEEDBACK[0]), 'Feedback filter G_C(s) on the '
              'tracking error y_p - x_m of the controller compensator: numerator, highest power of s first '
              '(default: the RTHS benchmark\'s PI 2 + 95/s)', read_only=False, check=_nonempty),
    ParamSpec('controller.feedback.denominator', list(BENCHMARK_FEEDBACK[1]), 'Denominator of G_C(s)',
              read_only=False, check=_nonempty),
    ParamSpec('controller.prefilter.numerator', list(BENCHMARK_PREFILTER[0]), 'Pre-filter G_T(s) on the target: '
              'numerator (default: the benchmark\'s phase lead (50.83 s + 8570.4)/(s + 8570.4); [1] and [1]: none)',
              read_only=False, check=_nonempty),
    ParamSpec('controller.prefilter.denominator', list(BENCHMARK_PREFILTER[1]), 'Denominator of G_T(s)',
              read_only=False, check=_nonempty),
    ParamSpec('controller.quantization', 0.0, 'A/D and D/A count around each discrete block of the controller '
              '(0 = off; the benchmark: 1/2^18)', 'm', minimum=0.0, read_only=False),
    ParamSpec('controller.saturation', 0.0, 'A/D and D/A range +/- this (0 = off; the benchmark: 3.8)', 'm',
              minimum=0.0, read_only=False),
    ParamSpec('controller.lead_time', 0.0, 'Controller compensator: predict the target this far ahead, x_N + tau x_N\' '
              '(0 = the benchmark\'s controller)', 's', minimum=0.0, maximum=0.1, read_only=False),
    ParamSpec('adaptive.forgetting', 0.999, 'RLS forgetting factor lambda (memory ~ 1/(1 - lambda) samples)',
              minimum=0.9, maximum=1.0, read_only=False),
)

#: Which compensator each parameter belongs to (for rebuilding on a change).
_OWNER = {'polynomial.order': 'polynomial', 'polynomial.delay': 'polynomial',
          'inverse_model.numerator': 'inverse_model', 'inverse_model.denominator': 'inverse_model',
          'inverse_model.pole_factor': 'inverse_model', 'adaptive.forgetting': 'adaptive',
          **{f'controller.{name}': 'controller' for name in (
              'feedback.numerator', 'feedback.denominator', 'prefilter.numerator', 'prefilter.denominator',
              'quantization', 'saturation', 'lead_time')}}


def build_compensator(name: str, values: Mapping[str, Any]) -> PositionCompensator:
    """One position compensator of a resolved parameter set."""
    rate = float(values['rate'])
    if name == 'polynomial':
        from rtht_transfer.polynomial import PolynomialCompensator

        return PolynomialCompensator(order=int(values['polynomial.order']), delay=float(values['polynomial.delay']),
                                     rate=rate)
    if name == 'inverse_model':
        return InverseModelCompensator(numerator=list(values['inverse_model.numerator']),
                                       denominator=list(values['inverse_model.denominator']),
                                       pole_factor=float(values['inverse_model.pole_factor']), rate=rate)
    if name == 'adaptive':
        return AdaptiveCompensator(rate=rate, forgetting=float(values['adaptive.forgetting']))
    if name == 'controller':
        return FeedbackController(
            rate=rate, feedback=(list(values['controller.feedback.numerator']),
                                 list(values['controller.feedback.denominator'])),
            prefilter=(list(values['controller.prefilter.numerator']),
                       list(values['controller.prefilter.denominator'])),
            quantization=float(values['controller.quantization']), saturation=float(values['controller.saturation']),
            lead_time=float(values['controller.lead_time']))
    raise ValueError(name)


def check_model(values: Mapping[str, Any]) -> None:
    """Raise ConfigError when the inverse-model parameters cannot be inverted or the controller's
    transfer functions are not a stable, proper controller."""
    build_compensator('controller', values)
    design_inverse(numerator=list(values['inverse_model.numerator']),
                   denominator=list(values['inverse_model.denominator']),
                   pole_factor=float(values['inverse_model.pole_factor']), rate=float(values['rate']))


def build_core(values: Mapping[str, Any]) -> TransferSystem:
    """The transfer system of a resolved parameter set."""
    return TransferSystem(
        rate=float(values['rate']),
        compensators={name: build_compensator(name, values) for name in NAMES if name != 'none'},
        selected=str(values['compensator']),
        friction=FrictionCompensator(rate=float(values['rate']),
                                     coulomb=float(values['friction_compensation.coulomb']),
                                     velocity_threshold=float(values['friction_compensation.velocity_threshold'])),
        friction_enabled=bool(values['friction_compensation.enabled']),
        switch_time_constant=float(values['switch_time_constant']),
        limiter=CommandLimiter(stroke=float(values['limits.displacement']), speed=float(values['limits.velocity']),
                               rate=float(values['rate']), max_clamped_steps=int(values['limits.max_clamped_steps'])),
    )


def apply_changes(core: TransferSystem, values: Mapping[str, Any], changed: Mapping[str, Any]) -> None:
    """Apply run-time parameter changes (``values`` already holds the new values)."""
    for name in sorted({_OWNER[n] for n in changed if n in _OWNER}):
        core.replace(name, build_compensator(name, values))
    if 'compensator' in changed:
        core.select(str(values['compensator']))
    if 'friction_compensation.enabled' in changed:
        core.friction_enabled = bool(values['friction_compensation.enabled'])
    if core.friction is not None:
        core.friction.coulomb = float(values['friction_compensation.coulomb'])
        core.friction.velocity_threshold = float(values['friction_compensation.velocity_threshold'])
