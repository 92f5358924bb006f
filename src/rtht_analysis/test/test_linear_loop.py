"""The stability boundary of the sampled loop, checked against runs of the loop it describes.

The linear model (``rtht_analysis.linear``) is written from the cores' conventions; here
it is held to independent truths: time-domain runs of the reference loop (the same
cores the nodes run) bisected on the growth of an impulse response, the continuous
root locus of the paper's G(s), and the definition of the delay margin.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtht_analysis.margins import margins_table, sampled_loop
from rtht_analysis.reference import run_reference
from rtht_common.errors import ConfigError

MODELS = ('ideal', 'delay', 'tf2', 'servo')


def _config(model: str, stiffness: float | None = None, **rig: object) -> dict[str, dict[str, object]]:
    config: dict[str, dict[str, object]] = {
        'numerical': {'excitation.type': 'impulse', 'excitation.amplitude': 10.0, 'excitation.pulse_width': 0.01,
                      'duration': 6.0},
        'rig_sim': {'actuator.model': model, 'specimen.model': 'linear', **rig},
        'passivity': {'b': 0.0},
    }
    if stiffness is not None:
        config['rig_sim']['specimen.stiffness'] = stiffness
    return config


def impulse_grows(model: str, stiffness: float, **rig: object) -> bool:
    """Whether the impulse response of the reference loop grows (b = 0, linear specimen).

    Compares the largest |x_P| over the last quarter of the run with that over the third
    quarter, once the fast modes have died out; a run the interlock aborts grew.
    """
    run = run_reference(_config(model, stiffness, **rig))
    if run.outcome != 'finished':
        return True
    x = run.traces['physical_feedback']['x']
    n = x.size
    return float(np.max(np.abs(x[3 * n // 4:]))) > float(np.max(np.abs(x[n // 2:3 * n // 4])))


def time_domain_boundary(model: str, *, low: float = 500.0, high: float = 60000.0, tolerance: float = 0.005,
                         **rig: object) -> float:
    """Stiffness (N/m) where the reference loop's impulse response turns from decaying to growing."""
    assert not impulse_grows(model, low, **rig) and impulse_grows(model, high, **rig)
    while high / low - 1.0 > tolerance:
        middle = math.sqrt(low * high)
        if impulse_grows(model, middle, **rig):
            high = middle
        else:
            low = middle
    return math.sqrt(low * high)


@pytest.mark.parametrize(('model', 'high'), [('ideal', 60000.0), ('delay', 10000.0), ('tf2', 10000.0),
                                             ('servo', 10000.0)])
def test_boundary_agrees_with_time_domain_runs_of_the_reference_loop(model: str, high: float) -> None:
    """Property of every actuator model: spectral radius 1 where the simulated loop starts to grow (2 %).

    The upper end of the bracket stays where the servo's 625 N drive limit does not yet
    turn the growth into a bounded limit cycle.
    """
    predicted = sampled_loop(_config(model)).critical_stiffness()
    assert predicted is not None
    measured = time_domain_boundary(model, high=high)
    assert predicted == pytest.approx(measured, rel=0.02)


def test_boundary_at_a_10khz_loop_rate_agrees_with_the_reference_loop() -> None:
    """The model follows the loop rate and internal rate (10 kHz loop: one internal step per period)."""
    rig = {'internal_rate': 10000.0}
    config = _config('servo', **rig)
    config['numerical']['rate'] = 10000.0
    config['numerical']['duration'] = 3.0
    for node in ('transfer', 'rig_sim', 'passivity'):
        config.setdefault(node, {})['rate'] = 10000.0
    predicted = sampled_loop(config).critical_stiffness()
    assert predicted is not None

    def grows(stiffness: float) -> bool:
        each = {node: dict(values) for node, values in config.items()}
        each['rig_sim']['specimen.stiffness'] = stiffness
        run = run_reference(each)
        x = run.traces['physical_feedback']['x']
        n = x.size
        return run.outcome != 'finished' or np.max(np.abs(x[3 * n // 4:])) > np.max(np.abs(x[n // 2:3 * n // 4]))

    assert not grows(0.98 * predicted) and grows(1.02 * predicted)


def _continuous_boundary(numerator: float) -> float:
    """Stiffness where (m s^2 + c s + k)(s^2 + a1 s + a0) + k_P b0 = 0 gets a right-half-plane root."""
    def continuous_unstable(k_p: float) -> bool:
        poly = np.polymul([1.0, 10.0, 1000.0], [1.0, 223.8, 61660.0])
        poly[-1] += k_p * numerator
        return bool(np.max(np.roots(poly).real) > 0.0)

    low, high = 1000.0, 5000.0
    for _ in range(50):
        middle = 0.5 * (low + high)
        low, high = (low, middle) if continuous_unstable(middle) else (middle, high)
    return low


def test_paper_g_of_s_in_lockstep_has_the_continuous_root_locus_boundary() -> None:
    """Lockstep has no net hold lag: the tf2 boundary equals that of the continuous loop (2.19 N/mm).

    Independent truth: the roots of (m s^2 + c s + k)(s^2 + a1 s + a0) + k_P b0 = 0 cross
    into the right half plane at the stiffness found by bisection here.
    """
    sampled = sampled_loop(_config('tf2')).critical_stiffness()
    assert sampled == pytest.approx(_continuous_boundary(72590.0), rel=0.005)
    assert sampled == pytest.approx(2190.0, rel=0.02)


def test_paper_g_of_s_at_unit_static_gain_has_its_root_locus_boundary_too() -> None:
    """The report's comparison figure for G(s) scaled to b0 = a0 (2.57 N/mm), held to the root locus."""
    sampled = sampled_loop(_config('tf2', **{'actuator.tf2.numerator': 61660.0})).critical_stiffness()
    assert sampled == pytest.approx(_continuous_boundary(61660.0), rel=0.005)


@pytest.mark.parametrize('model', MODELS)
def test_delay_margin_changes_sign_at_the_critical_stiffness(model: str) -> None:
    """The frequency-domain margin and the eigenvalues describe one boundary."""
    loop = sampled_loop(_config(model))
    critical = loop.critical_stiffness()
    assert critical is not None
    assert loop.delay_margin(0.99 * critical) > 0.0 > loop.delay_margin(1.01 * critical)


@pytest.mark.parametrize('model', ('servo', 'tf2'))
def test_adding_the_delay_margin_as_latency_brings_the_loop_to_its_boundary(model: str) -> None:
    """Definition of the delay margin: that much extra command delay makes the loop marginal.

    The latency is applied in whole internal steps (50 us at 20 kHz), so the margin is
    checked to that resolution.
    """
    stiffness = 1500.0
    loop = sampled_loop(_config(model))
    margin = loop.delay_margin(stiffness)
    step = 1.0 / 20000.0
    before = sampled_loop(_config(model), latency=margin - step)
    after = sampled_loop(_config(model), latency=margin + step)
    assert before.spectral_radius(stiffness) < 1.0 < after.spectral_radius(stiffness)


def test_latency_lowers_the_boundary_as_a_pure_delay_actuator_does() -> None:
    """An ideal actuator behind 3 ms of command latency is the 3 ms delay actuator (same sampled loop)."""
    ideal_late = sampled_loop(_config('ideal'), latency=0.003).critical_stiffness()
    delay = sampled_loop(_config('delay', **{'actuator.delay': 0.003})).critical_stiffness()
    assert ideal_late is not None and delay is not None
    assert ideal_late == pytest.approx(delay, rel=1e-6)


def test_margins_table_gives_the_cubic_amplitude_of_the_boundary() -> None:
    """On the cubic specimen the tangent stiffness 3 k3 x^2 + k1 reaches the boundary at the printed amplitude."""
    table = margins_table({'rig_sim': {'actuator.model': 'servo'}}, low=500.0, high=5000.0, points=5)
    assert table.critical is not None and table.critical_displacement is not None
    x = table.critical_displacement
    assert 3.0 * 1.4e6 * x * x + 2130.0 == pytest.approx(table.critical, rel=1e-9)


def test_a_compensated_loop_is_refused_rather_than_analysed_wrongly() -> None:
    with pytest.raises(ConfigError, match='compensator=none'):
        sampled_loop({'transfer': {'compensator': 'inverse_model'}})
    with pytest.raises(ConfigError, match='displacement'):
        sampled_loop({'numerical': {'mode': 'displacement'}})
    for timing in ('lockstep', 'realtime'):
        with pytest.raises(ConfigError, match='latency must be >= 0 s'):
            margins_table({}, low=1000.0, high=2000.0, points=2, latency=-0.001, timing=timing)


def test_a_realtime_loop_is_the_lockstep_loop_delayed_by_whole_periods_of_its_latency() -> None:
    """Real time uses the answer to demand j one period after it was made, as lockstep does, when the
    loop latency is at most a period (plus the computing margin); each whole period beyond delays it
    one more. The boundary is that of the lockstep loop with that much command delay."""
    from rtht_analysis.margins import realtime_latency

    assert realtime_latency(0.0023, 1000.0) == pytest.approx(0.002)
    assert realtime_latency(0.002, 1000.0) == pytest.approx(0.001)
    assert realtime_latency(0.00109, 1000.0) == 0.0  # one period + computing time: the lockstep loop
    assert realtime_latency(0.0, 1000.0) == 0.0
    config = {'rig_sim': {'actuator.model': 'servo'}}
    assert margins_table(config, low=1000.0, high=2000.0, points=2, latency=0.00105,
                         timing='realtime').critical == pytest.approx(sampled_loop(config).critical_stiffness())
    realtime = margins_table(config, low=1000.0, high=2000.0, points=2, latency=0.0023, timing='realtime')
    delayed = sampled_loop(config, latency=0.002).critical_stiffness()
    lockstep = sampled_loop(config).critical_stiffness()
    assert realtime.critical == pytest.approx(delayed, rel=1e-9)
    assert realtime.critical is not None and lockstep is not None and realtime.critical < lockstep


@pytest.mark.parametrize('latency_steps', [7, 40, 50, 130])
def test_latency_in_whole_periods_is_the_delay_line_of_internal_steps(latency_steps: int) -> None:
    """The loop keeps whole periods of latency as held commands in flight (small matrices, fast)
    and only the rest as internal steps: the same loop as a delay line of every internal step."""
    from dataclasses import replace

    from rtht_analysis.linear import with_latency

    loop = replace(sampled_loop(_config('servo')), latency_steps=latency_steps)
    assert loop.substeps == 20  # 1 kHz, 20 kHz internal: 40 steps are 2 periods, 130 are 6.5
    line = replace(loop, actuator=with_latency(loop.actuator, latency_steps), latency_steps=0)
    assert loop.open_loop(1500.0)[0].shape[0] < line.open_loop(1500.0)[0].shape[0] or latency_steps < 20
    frequencies = np.linspace(0.5, 450.0, 200)
    np.testing.assert_allclose(loop.frequency_response(1500.0, frequencies),
                               line.frequency_response(1500.0, frequencies), rtol=1e-9, atol=1e-12)
    for stiffness in (1500.0, 4000.0):
        assert loop.spectral_radius(stiffness) == pytest.approx(line.spectral_radius(stiffness), rel=1e-9)


#: A two-degree-of-freedom servo (command gain g, no integral) is exactly G(s) in the linear regime with
#: the specimen on the armature: Kv = a1 M, Kp = (a0 M - k_P) / Kv, g = b0 M / (Kv Kp) (groundwork of the
#: calibrated rig, issue 12).
PAPER_G_SERVO = {'actuator.kv': 223.8 * 2.0, 'actuator.kp': (61660.0 * 2.0 - 2130.0) / (223.8 * 2.0),
                 'actuator.ki': 0.0,
                 'actuator.command_gain': 72590.0 * 2.0 / (61660.0 * 2.0 - 2130.0)}


def test_a_servo_with_a_command_gain_identifies_as_the_papers_g_and_shares_its_boundary() -> None:
    from pathlib import Path

    from rtht_analysis.identify import identify
    from rtht_bringup.config import load_config

    sweep = Path(__file__).resolve().parents[2] / 'rtht_bringup' / 'config' / 'identify_sweep.yaml'
    sets = [f'rig_sim.{name}={value!r}' for name, value in PAPER_G_SERVO.items()]
    run = run_reference(load_config(sweep, [*sets, 'rig_sim.friction.coulomb=0.0',
                                            'transfer.friction_compensation.enabled=false']))
    fit = identify(run.traces['actuator_command']['x'], run.traces['physical_feedback']['x'], 1000.0,
                   band=(0.1, 50.0))
    frequencies = np.logspace(-1, np.log10(50.0), 60)
    s = 2j * np.pi * frequencies
    paper = 72590.0 / (s ** 2 + 223.8 * s + 61660.0)
    model = fit.model.b0 / (s ** 2 + fit.model.a1 * s + fit.model.a0)
    assert np.max(np.abs(20 * np.log10(np.abs(model / paper)))) < 2.0
    assert np.max(np.abs(np.degrees(np.angle(model / paper)))) < 6.0
    servo = sampled_loop(_config('servo', **PAPER_G_SERVO)).critical_stiffness()
    paper_loop = sampled_loop(_config('tf2')).critical_stiffness()
    assert servo is not None and paper_loop is not None
    assert servo == pytest.approx(paper_loop, rel=0.05)
    # ... and the model of this servo agrees with time-domain runs of the loop it describes.
    assert servo == pytest.approx(time_domain_boundary('servo', high=10000.0, **PAPER_G_SERVO), rel=0.02)
