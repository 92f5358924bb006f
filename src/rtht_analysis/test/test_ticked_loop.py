"""The ticked loop (what the composed clock thread runs) is the lockstep loop: same calls, same numbers."""

from __future__ import annotations

import numpy as np

from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.reference import run_reference
from rtht_common.step import TickedLoop
from rtht_numerical import config as numerical_config
from rtht_passivity import config as passivity_config
from rtht_rig_sim import config as rig_config
from rtht_transfer import config as transfer_config

CUBIC = {'numerical': {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0,
                       'duration': 0.5},
         'rig_sim': {'specimen.model': 'cubic'}, 'passivity': {'b': 25.0}}


def _ticked(config: dict) -> tuple[dict[str, list[float]], int]:
    values = resolve_graph(config, LOOP_NODES)
    loop = TickedLoop(numerical=numerical_config.build_core(values['numerical']),
                      transfer=transfer_config.build_core(values['transfer']),
                      rig=rig_config.build_core(values['rig_sim']),
                      passivity=passivity_config.build_core(values['passivity']),
                      steps=numerical_config.total_steps(values['numerical']))
    traces: dict[str, list[float]] = {'demand': [], 'command': [], 'feedback_f': [], 'delta_e': [], 'c_d': []}
    index = 0
    while True:
        tick = loop.tick(index)
        if tick.closed is not None:
            traces['feedback_f'].append(tick.closed.reading.f)
            traces['delta_e'].append(tick.closed.energy.delta_e)
            traces['c_d'].append(tick.closed.damper_rate)
        if tick.opened is None:
            return traces, index
        traces['demand'].append(tick.opened.sample.x)
        traces['command'].append(tick.opened.command.x)
        index += 1


def test_the_ticked_loop_equals_the_lockstep_reference_sample_for_sample() -> None:
    reference = run_reference(CUBIC)
    traces, last_tick = _ticked(CUBIC)
    assert last_tick == reference.total_steps  # steps + 1 ticks: the last only closes
    assert np.array_equal(traces['demand'], reference.traces['displacement_demand']['x'])
    assert np.array_equal(traces['command'], reference.traces['actuator_command']['x'])
    assert np.array_equal(traces['feedback_f'], reference.traces['physical_feedback']['f'])
    assert np.array_equal(traces['delta_e'], reference.traces['energy']['delta_e'])
    assert np.array_equal(traces['c_d'], reference.traces['passivity_damping']['damper_rate'])
    assert np.max(np.abs(traces['feedback_f'])) > 0.1  # the loop moved
