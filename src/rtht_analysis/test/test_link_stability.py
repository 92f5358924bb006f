"""A network in the loop: what 2 ms of one-way delay does to the paper's test (reference loop, no ROS).

The link emulator's lockstep relays are run in the reference loop as the ``link`` node runs
them in the graph (``tests/test_graph_distributed.py`` holds the graph to this loop sample
for sample). The independent truth is the exact sampled-loop model with the link's round
trip as latency, itself held here to time-domain runs of the linked loop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rtht_analysis.margins import margins_table, sampled_loop
from rtht_analysis.reference import run_reference, summarise
from rtht_bringup.config import load_config

SINE = {'excitation.type': 'sine', 'excitation.amplitude': 8.0, 'excitation.frequency': 5.0, 'duration': 5.0}
SERVO_CUBIC = {'actuator.model': 'servo', 'specimen.model': 'cubic'}
SWEEP = Path(__file__).resolve().parents[2] / 'rtht_bringup' / 'config' / 'stability_sweep.yaml'


def _run(b: float, *, link: bool, delay: float = 0.002) -> dict:
    config = {'numerical': SINE, 'rig_sim': SERVO_CUBIC, 'passivity': {'b': b}, 'link': {'delay': delay}}
    return summarise(run_reference(config, link=link))


def test_the_margins_model_of_the_linked_loop_puts_the_cubic_specimen_on_the_unstable_side() -> None:
    """2 ms each way: the boundary falls from above the specimen's 2.13 N/mm to below it."""
    config = {'rig_sim': SERVO_CUBIC, 'link': {'delay': 0.002}}
    alone = margins_table(config, low=500.0, high=5000.0, points=2).critical
    linked = margins_table(config, low=500.0, high=5000.0, points=2, link=True).critical
    assert alone is not None and linked is not None
    assert linked < 2130.0 < alone


@pytest.mark.parametrize('model', ['tf2', 'servo'])
def test_the_linked_loop_model_agrees_with_impulse_runs_of_the_linked_reference_loop(model: str) -> None:
    """Spectral radius 1 where the linked loop's impulse response turns from decaying to growing
    (the servo: the 1.455 N/mm the README and the demo quote for the linked loop)."""
    base = {'numerical': {'excitation.type': 'impulse', 'excitation.amplitude': 10.0,
                          'excitation.pulse_width': 0.01, 'duration': 6.0},
            'rig_sim': {'actuator.model': model, 'specimen.model': 'linear'}, 'passivity': {'b': 0.0},
            'link': {'delay': 0.002}}
    critical = sampled_loop(base, latency=0.004).critical_stiffness()
    assert critical is not None

    def grows(stiffness: float) -> bool:
        config = {**base, 'rig_sim': {**base['rig_sim'], 'specimen.stiffness': stiffness}}
        run = run_reference(config, link=True)
        if run.outcome != 'finished':
            return True
        x = run.traces['physical_feedback']['x']
        n = x.size
        return float(np.max(np.abs(x[3 * n // 4:]))) > float(np.max(np.abs(x[n // 2:3 * n // 4])))

    assert not grows(0.97 * critical)
    assert grows(1.03 * critical)


def test_servo_cubic_8n_sine_stable_alone_unstable_over_the_link_at_b0_stable_with_passivity() -> None:
    alone = _run(0.0, link=False)
    assert alone['outcome'] == 'finished' and alone['peak_abs_x_physical'] < 0.008
    unstable = _run(0.0, link=True)
    assert unstable['outcome'] == 'aborted'
    assert unstable['reason'].startswith('rig_sim: displacement limit 0.05 m exceeded')
    controlled = _run(25.0, link=True)
    assert controlled['outcome'] == 'finished'
    assert controlled['peak_abs_x_physical'] < 0.015


@pytest.mark.parametrize(('b', 'outcome'), [(0.0, 'aborted'), (25.0, 'finished')])
def test_the_demo_sweep_over_the_link(b: float, outcome: str) -> None:
    config = load_config(SWEEP, [f'passivity.b={b!r}', 'link.delay=0.002'])
    assert summarise(run_reference(config, link=True))['outcome'] == outcome


def test_a_link_with_no_delay_changes_nothing() -> None:
    config = {'numerical': SINE, 'rig_sim': SERVO_CUBIC, 'passivity': {'b': 25.0}}
    alone, linked = run_reference(config), run_reference({**config, 'link': {'delay': 0.0}}, link=True)
    for topic, fields in alone.traces.items():
        for name, values in fields.items():
            assert np.array_equal(values, linked.traces[topic][name]), f'{topic}.{name}'
