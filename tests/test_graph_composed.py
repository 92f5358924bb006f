"""Integration: the composed loop (``rtht run --composed``), intra-process on one clock thread.

Behaviour only, never timing: a real-time composed run is the lockstep run sample for sample
(the cores are called in lockstep's order, on deadlines); ``b`` set through the parameter
service mid-run takes effect at one step boundary; the recorder, a reader in another process,
gets every sample of every loop topic, at 1 kHz and at 4096 Hz. How well the deadlines hold
is measured in ``bench/realtime.py``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from rtht_analysis.bag import read_test_bag
from rtht_analysis.reference import run_reference
from rtht_bringup.launcher import run_test
from rtht_common.topics import FIELDS

pytestmark = pytest.mark.graph

#: Real time on every loop node, judged by its physics only (a loaded host may overrun).
REALTIME = {'timing.mode': 'realtime', 'timing.max_overrun_fraction': 1.0, 'timing.max_input_age': 5.0}
CUBIC_SINE = {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0}


def _realtime(config: dict, rate: float = 1000.0) -> dict:
    out = {node: {**REALTIME, 'rate': rate, **config.get(node, {})}
           for node in ('numerical', 'transfer', 'rig_sim', 'passivity')}
    out['rig_sim'].setdefault('internal_rate', max(20000.0, rate))
    return out


def _assert_every_step_recorded(bag_path: Path, steps: int) -> None:
    bag = read_test_bag(bag_path)
    for topic in FIELDS:
        assert bag.traces[topic]['step'].tolist() == list(range(steps)), f'{topic}: not every step in the bag'


def test_a_realtime_composed_run_equals_the_lockstep_reference_sample_for_sample(tmp_path: Path) -> None:
    config = _realtime({'numerical': {**CUBIC_SINE, 'duration': 2.0}, 'rig_sim': {'specimen.model': 'cubic'},
                        'passivity': {'b': 25.0}})
    result = run_test(config, tmp_path / 'run', progress=None, composed=True)
    summary = result.summary
    assert summary['outcome'] == 'finished', summary['reason']
    timing = summary['timing']
    assert timing['mode'] == 'realtime' and timing['late_samples'] == 0 and timing['first_late_steps'] == []
    # In time: 2 s of periods on the wall clock (late periods run back to back, none is skipped).
    assert timing['nodes']['numerical']['periods'] == 2000
    assert 1.9 < timing['test_wall_time_s'] < 4.0
    reference = run_reference({node: {k: v for k, v in values.items() if not k.startswith('timing.')}
                               for node, values in config.items()})
    bag = read_test_bag(result.bag)
    for topic, columns in FIELDS.items():
        for name in columns:
            assert np.array_equal(bag.traces[topic][name], reference.traces[topic][name]), f'{topic}.{name}'
    assert np.max(np.abs(bag.traces['physical_feedback']['x'])) > 1e-3


def test_b_set_through_the_parameter_service_mid_run_changes_at_one_step_boundary(tmp_path: Path) -> None:
    from rtht_common.testing import ParameterChanger

    tuner = ParameterChanger(node='passivity', name='b', value=25.0, at_step=1000)
    config = _realtime({'numerical': {**CUBIC_SINE, 'duration': 4.0, 'status_interval': 100,
                                      'start.required_nodes': ['transfer', 'rig_sim', 'passivity', 'recorder',
                                                               'tuner']},
                        'rig_sim': {'actuator.model': 'delay', 'specimen.model': 'linear'},
                        'passivity': {'b': 1.0}})
    result = run_test(config, tmp_path / 'run', progress=None, composed=True)
    assert tuner.join().successful
    assert result.summary['outcome'] == 'finished', result.summary['reason']
    energy = read_test_bag(result.bag).traces['energy']
    gain = energy['gain']
    switch = int(np.argmax(gain == 25.0))
    assert gain[0] == 1.0 and 1000 <= switch < gain.size
    assert np.all(gain[:switch] == 1.0) and np.all(gain[switch:] == 25.0)
    # The run from the switch on is the lockstep loop with b changed at that very step.
    reference = run_reference({node: {k: v for k, v in values.items() if not k.startswith(('timing.', 'start.'))}
                               for node, values in config.items()}, gains={switch: 25.0})
    assert np.array_equal(energy['delta_e'], reference.traces['energy']['delta_e'])


def test_a_4096_hz_composed_test_starts_and_records_every_step_while_every_core_is_busy(tmp_path: Path) -> None:
    """The bag holds every step of a 4096 Hz composed run, with a CPU-bound process a core beside the test.
    The loop's publisher process, slack work under ``SCHED_IDLE`` while the clock runs, made its writers before
    at the normal policy (idle from its own start, it got no core and the test never started: "graph incomplete
    after 30 s: missing a publisher of displacement_demand"), and is made normal by the composed process once
    the clock has stopped (it could not make itself normal without a core, and the launcher took its part with
    a third of the steps)."""
    import subprocess
    import sys

    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(os.cpu_count() or 2)]
    try:
        config = _realtime({'numerical': {**CUBIC_SINE, 'duration': 1.0}, 'passivity': {'b': 25.0}}, rate=4096.0)
        result = run_test(config, tmp_path / 'run', progress=None, composed=True)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert result.summary['outcome'] == 'finished', result.summary['reason']
    _assert_every_step_recorded(result.bag, 4096)
    # The recorder waited for the publisher process's last samples, and closed once they were in.
    assert 'closing an incomplete bag' not in result.logs['recorder'].read_text()


def test_lockstep_composed_hands_every_sample_to_the_outside_reader(tmp_path: Path) -> None:
    config = {'numerical': {**CUBIC_SINE, 'duration': 3.0}, 'passivity': {'b': 25.0}}
    result = run_test(config, tmp_path / 'run', progress=None, composed=True)
    assert result.summary['outcome'] == 'finished', result.summary['reason']
    _assert_every_step_recorded(result.bag, 3000)


def test_a_second_publisher_of_a_loop_topic_ends_a_composed_test_saying_so(tmp_path: Path) -> None:
    """The composed loop's publisher process looks for another graph (a second publisher of the numerical
    node's inputs) and the test ends aborted with the numerical node's own reason, its bag readable."""
    import json
    import threading

    import rclpy

    from rtht_bringup.launcher import LaunchError
    from rtht_msgs.msg import PhysicalFeedback

    config = _realtime({'numerical': {**CUBIC_SINE, 'duration': 60.0}, 'passivity': {'b': 25.0}}, rate=500.0)
    running = threading.Event()
    ended: dict[str, str] = {}

    def composed_test() -> None:
        try:
            run_test(config, tmp_path / 'run', namespace='/crowded', progress=None, composed=True,
                     on_running=running.set)
        except LaunchError as error:
            ended['error'] = str(error)

    thread = threading.Thread(target=composed_test)
    thread.start()
    context = rclpy.Context()
    rclpy.init(context=context)
    stranger = rclpy.create_node('stranger', namespace='/crowded', context=context)
    try:
        assert running.wait(timeout=120.0), 'the composed test did not start'
        stranger.create_publisher(PhysicalFeedback, 'physical_feedback', 10)
        thread.join(timeout=60.0)
        assert not thread.is_alive(), 'the composed test ran on beside a second publisher of its feedback'
    finally:
        stranger.destroy_node()
        rclpy.try_shutdown(context=context)
        thread.join(timeout=60.0)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted', summary
    assert summary['reason'].startswith('numerical: 2 publishers on physical_feedback (feedback)') or \
        '2 publishers on physical_feedback (feedback): a loop topic has exactly one' in summary['reason'], summary
    assert summary['steps'] < 30_000
    read_test_bag(tmp_path / 'run' / 'bag')
