"""Parameters of the ``rig_sim`` node and the core they build (pure, no rclpy)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rtht_common.errors import ConfigError
from rtht_common.params import ParamSpec, rate_spec, reaction_specs, record_spec, safety_specs, timing_specs
from rtht_rig_sim import actuator as act
from rtht_rig_sim.friction import FRICTION_MODELS, LuGre, Stribeck
from rtht_rig_sim.plant import LOAD_CELLS, BenchmarkPlant, BenchmarkPlantParameters, transfer_function_plant
from rtht_rig_sim.rig import Rig, substeps_for
from rtht_rig_sim.specimen import MODELS as SPECIMEN_MODELS
from rtht_rig_sim.specimen import PAPER_CUBIC_K1, PAPER_CUBIC_K3, Specimen

_GAINS = act.ServoGains()
_BENCHMARK = BenchmarkPlantParameters()


def _coefficients(value: Any) -> str | None:
    if len(value) < 1:
        return f'must list at least one coefficient (highest power of s first), got {list(value)!r}'
    return None

PARAMETERS: tuple[ParamSpec, ...] = (
    rate_spec(),
    *timing_specs(),
    record_spec(),
    *safety_specs(),
    *reaction_specs(),
    ParamSpec('timing.hold', 'arrival',
              'Realtime, separate processes: arrival -- integrate each period as its command arrives (the '
              'lockstep loop run in time: the rig\'s hold is the clock\'s period); clock -- a wall-clock timer '
              'of the rig\'s own holds the newest command over each period, like hardware on its own clock',
              choices=('arrival', 'clock')),
    ParamSpec('internal_rate', 20000.0, 'Internal integration rate of the rig (at least the loop rate)',
              'Hz', minimum=10000.0, maximum=1.0e6),
    ParamSpec('actuator.model', 'servo', 'Transfer-system model', choices=act.MODELS),
    ParamSpec('actuator.delay', 0.003, 'Pure delay of the delay model (paper section 4)', 's',
              minimum=0.0, maximum=1.0),
    ParamSpec('actuator.tf2.numerator', 72590.0, 'b0 of G(s) = b0/(s^2 + a1 s + a0) (paper 2.3)', '1/s^2'),
    ParamSpec('actuator.tf2.a1', 223.8, 'a1 of G(s)', '1/s', minimum=0.0),
    ParamSpec('actuator.tf2.a0', 61660.0, 'a0 of G(s)', '1/s^2', minimum=0.0, exclusive_minimum=True),
    ParamSpec('actuator.transfer_function.numerator', [72590.0], 'Numerator of x_P/u = N(s)/D(s) of the '
              'transfer_function model, highest power of s first (default: the paper\'s G(s), section 2.3)',
              check=_coefficients),
    ParamSpec('actuator.transfer_function.denominator', [1.0, 223.8, 61660.0], 'Denominator D(s) of the '
              'transfer_function model, highest power first; stable, of higher order than N(s)', check=_coefficients),
    ParamSpec('benchmark.gain', _BENCHMARK.gain, 'RTHS benchmark plant: command gain ahead of the servo-valve '
              '(F1_input_file.m)', minimum=0.0, exclusive_minimum=True),
    ParamSpec('benchmark.a1_beta0', _BENCHMARK.a1_beta0, 'Benchmark servo-valve gain a1 beta0 (Table 2)',
              'N/(m s)', minimum=0.0, exclusive_minimum=True),
    ParamSpec('benchmark.beta1', _BENCHMARK.beta1, 'Benchmark servo-valve beta1 of s^2 + beta1 s + beta2 (Table 2)',
              '1/s', minimum=0.0, exclusive_minimum=True),
    ParamSpec('benchmark.beta2', _BENCHMARK.beta2, 'Benchmark servo-valve beta2 (Table 2)', '1/s^2', minimum=0.0,
              exclusive_minimum=True),
    ParamSpec('benchmark.a2', _BENCHMARK.a2, 'Benchmark control-structure interaction: velocity feedback a2 '
              '(Table 2)', 'N s/m', minimum=0.0),
    ParamSpec('benchmark.a3', _BENCHMARK.a3, 'Benchmark actuator pole a3 of 1/(s + a3) (Table 2)', '1/s',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('benchmark.mass', _BENCHMARK.mass, 'Benchmark experimental substructure mass m_e (Table 2)', 'kg',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('benchmark.stiffness', _BENCHMARK.stiffness, 'Benchmark experimental substructure stiffness k_e '
              '(Table 2)', 'N/m', minimum=0.0, exclusive_minimum=True),
    ParamSpec('benchmark.damping_ratio', _BENCHMARK.damping_ratio, 'Benchmark specimen damping ratio zeta_e: '
              'c_e = 2 zeta_e sqrt(k_e m_e) (F1_input_file.m)', minimum=0.0),
    ParamSpec('benchmark.load_cell', 'difference', 'What the load cell reads on the benchmark plant: difference -- '
              'm_e x\'\' + c_e x\' + k_e x by backward differences over the loop period (the benchmark\'s '
              'FEEDBACK FORCE block); actuator -- the actuator force itself', choices=LOAD_CELLS),
    ParamSpec('actuator.mass', 2.0, 'Armature mass of the servo model (Table 1)', 'kg',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('actuator.kp', _GAINS.kp, 'Servo position-loop gain (velocity demand per metre)', '1/s',
              minimum=0.0),
    ParamSpec('actuator.ki', _GAINS.ki, 'Servo integral gain on position error', '1/s^2', minimum=0.0),
    ParamSpec('actuator.command_gain', 1.0, 'Servo command pre-gain g: the loops act on g * command - x (a '
              'two-degree-of-freedom servo; with ki = 0 its static gain differs from 1, like the paper\'s G(s))',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('actuator.kv', _GAINS.kv, 'Servo velocity-loop gain (drive force per m/s)', 'N s/m',
              minimum=0.0),
    ParamSpec('actuator.force_limit', 625.0, 'Peak drive force (Table 1)', 'N',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('actuator.speed_limit', 4.7, 'Maximum speed (Table 1)', 'm/s',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('friction.coulomb', 0.0, 'Coulomb friction force on the armature (servo model)', 'N',
              minimum=0.0),
    ParamSpec('friction.model', 'coulomb', 'Friction law of the servo armature: coulomb (stick band), stribeck '
              '(static break-away, Stribeck drop, viscous) or lugre (bristle model, pre-sliding)',
              choices=FRICTION_MODELS),
    ParamSpec('friction.static', 0.0, 'Static (break-away) friction level F_S, >= friction.coulomb (stribeck, '
              'lugre; 0 = friction.coulomb)', 'N', minimum=0.0),
    ParamSpec('friction.stribeck_velocity', 0.001, 'Stribeck velocity v_S of the drop from F_S to F_C '
              '(stribeck, lugre)', 'm/s', minimum=0.0, exclusive_minimum=True),
    ParamSpec('friction.viscous', 0.0, 'Viscous friction sigma_2 (stribeck, lugre)', 'N s/m', minimum=0.0),
    ParamSpec('friction.bristle_stiffness', 100000.0, 'LuGre bristle stiffness sigma_0', 'N/m', minimum=0.0,
              exclusive_minimum=True),
    ParamSpec('friction.bristle_damping', 300.0, 'LuGre bristle damping sigma_1', 'N s/m', minimum=0.0),
    ParamSpec('specimen.model', 'cubic', 'Physical substructure force law', choices=SPECIMEN_MODELS),
    ParamSpec('specimen.stiffness', PAPER_CUBIC_K1,
              'Linear stiffness k_L (linear) or linear term k1 (cubic, paper: 2.13 N/mm)', 'N/m',
              minimum=0.0),
    ParamSpec('specimen.cubic_stiffness', PAPER_CUBIC_K3,
              'Cubic term k3 of f_P = k3 x^3 + k1 x (paper: 0.0014 N/mm^3)', 'N/m^3', minimum=0.0),
    ParamSpec('encoder.resolution', 0.0, 'Encoder quantisation step (0 = off)', 'm', minimum=0.0),
    ParamSpec('encoder.noise', 0.0, 'Encoder (displacement transducer) noise standard deviation, added before '
              'quantisation (0 = off; the benchmark: 1.6e-5 m, its 6.25e-14 noise power at 4096 Hz)', 'm',
              minimum=0.0),
    ParamSpec('load_cell.noise', 0.0, 'Load-cell noise standard deviation (0 = off)', 'N', minimum=0.0),
    ParamSpec('seed', 0, 'Seed of the load-cell noise generator', minimum=0, integer=True),
    ParamSpec('limits.displacement', 0.05, 'Interlock: abort the test when |x_P| exceeds this', 'm',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('limits.velocity', 4.7, 'Interlock: abort when the armature moves faster than this over a loop '
              'period (paper Table 1)', 'm/s', minimum=0.0, exclusive_minimum=True),
    ParamSpec('limits.acceleration', 542.0, 'Interlock: abort when the armature accelerates more than this over '
              'a loop period (paper Table 1; servo and tf2 only: the ideal and delay models impose the command, '
              'whose steps are not an armature\'s acceleration)', 'm/s^2', minimum=0.0, exclusive_minimum=True),
    ParamSpec('limits.force', 625.0, 'Interlock: abort when |f_P| on the load cell exceeds this (peak force, '
              'paper Table 1)', 'N', minimum=0.0, exclusive_minimum=True),
    ParamSpec('safety.ramp_time', 0.1, 'Safe state: hold the last safe position and ramp the feed-forward force '
              'to zero over this time', 's', minimum=0.0),
)


def build_friction(values: Mapping[str, Any]) -> Stribeck | LuGre | None:
    """The servo armature's friction law (None: the Coulomb law of the actuator itself)."""
    model = values['friction.model']
    if model == 'coulomb':
        return None
    coulomb = float(values['friction.coulomb'])
    common = {'coulomb': coulomb, 'static': max(float(values['friction.static']), coulomb),
              'stribeck_velocity': float(values['friction.stribeck_velocity']),
              'viscous': float(values['friction.viscous'])}
    if model == 'stribeck':
        return Stribeck(**common)
    return LuGre(**common, bristle_stiffness=float(values['friction.bristle_stiffness']),
                 bristle_damping=float(values['friction.bristle_damping']))


def check(values: Mapping[str, Any]) -> str | None:
    """Why a combination of rig parameters is refused (the friction law's, a transfer function that
    is not a stable, strictly proper actuator), or None."""
    try:
        build_friction(values)
        if values['actuator.model'] in ('transfer_function', 'benchmark'):
            build_actuator(values, 1e-4)
    except ConfigError as error:
        return str(error)
    return None


def build_actuator(values: Mapping[str, Any], h: float) -> act.Actuator:
    """Actuator model of a resolved parameter set (``h``: internal step, s)."""
    model = values['actuator.model']
    if model == 'ideal':
        return act.IdealActuator()
    if model == 'delay':
        return act.DelayActuator(delay=float(values['actuator.delay']), h=h)
    if model == 'tf2':
        return act.SecondOrderActuator(numerator=float(values['actuator.tf2.numerator']),
                                       a1=float(values['actuator.tf2.a1']),
                                       a0=float(values['actuator.tf2.a0']), h=h)
    if model == 'transfer_function':
        return transfer_function_plant(list(values['actuator.transfer_function.numerator']),
                                       list(values['actuator.transfer_function.denominator']))
    if model == 'benchmark':
        return BenchmarkPlant(benchmark_parameters(values), load_cell=str(values['benchmark.load_cell']))
    if model == 'servo':
        return act.ServoActuator(
            mass=float(values['actuator.mass']),
            gains=act.ServoGains(kp=float(values['actuator.kp']), ki=float(values['actuator.ki']),
                                 kv=float(values['actuator.kv'])),
            coulomb=float(values['friction.coulomb']),
            friction=build_friction(values),
            command_gain=float(values['actuator.command_gain']),
            force_limit=float(values['actuator.force_limit']),
            speed_limit=float(values['actuator.speed_limit']),
        )
    raise ConfigError(f'unknown actuator.model {model!r}')


def benchmark_parameters(values: Mapping[str, Any]) -> BenchmarkPlantParameters:
    """The benchmark plant's parameters of a resolved parameter set."""
    return BenchmarkPlantParameters(**{name: float(values[f'benchmark.{name}']) for name in (
        'gain', 'a1_beta0', 'a2', 'a3', 'beta1', 'beta2', 'mass', 'stiffness', 'damping_ratio')})


def build_specimen(values: Mapping[str, Any]) -> Specimen:
    """The specimen law of a resolved parameter set."""
    return Specimen(model=str(values['specimen.model']), stiffness=float(values['specimen.stiffness']),
                    cubic_stiffness=float(values['specimen.cubic_stiffness']))


def build_core(values: Mapping[str, Any]) -> Rig:
    """The rig core of a resolved parameter set."""
    rate = float(values['rate'])
    internal_rate = max(float(values['internal_rate']), rate)
    h = 1.0 / rate / substeps_for(rate, internal_rate)
    specimen = build_specimen(values)
    return Rig(rate=rate, internal_rate=internal_rate, actuator=build_actuator(values, h),
               specimen=specimen, displacement_limit=float(values['limits.displacement']),
               encoder_resolution=float(values['encoder.resolution']),
               load_cell_noise=float(values['load_cell.noise']), seed=int(values['seed']),
               encoder_noise=float(values['encoder.noise']),
               velocity_limit=float(values['limits.velocity']),
               acceleration_limit=(math.inf if values['actuator.model'] in ('ideal', 'delay', 'transfer_function')
                                   else float(values['limits.acceleration'])),
               force_limit=float(values['limits.force']),
               ramp_time=float(values['safety.ramp_time']))
