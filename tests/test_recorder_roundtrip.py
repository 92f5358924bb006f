"""Bag round trip: messages published over DDS, recorded, read back equal (sqlite3 and mcap)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader

from rtht_analysis.bag import read_test_bag, typestore
from rtht_bringup.recorder import RecorderNode
from rtht_common.qos import loop_qos, status_qos
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs import msg


def _exchange(executor: SingleThreadedExecutor, recorder: RecorderNode, energy: Any, status: Any,
              sent: list[msg.Energy]) -> None:
    """Publish 100 energy samples and the end of the test; wait for the bag to close.

    Only ``energy`` is published, so the recorder finds the other loop topics
    incomplete and closes after ``complete_timeout``, as it does for a broken graph.
    """
    assert spin_until(executor, lambda: energy.get_subscription_count() > 0)
    for step in range(100):
        sample = msg.Energy(step=step, e_physical=0.1 * step, e_numerical=0.05 * step, delta_e=0.05 * step,
                            damper_rate=1.25 * step, damper_force=-0.5, gain=25.0)
        sample.header.stamp.sec = 1000
        sample.header.stamp.nanosec = step * 1_000_000
        energy.publish(sample)
        sent.append(sample)
    final = msg.TestStatus(step=100, total_steps=100, state=msg.TestStatus.STATE_FINISHED, node='numerical')
    final.header.stamp.sec = 1000
    final.header.stamp.nanosec = 100_000_000
    assert spin_until(executor, lambda: recorder.counts['energy'] == 100)
    status.publish(final)
    assert spin_until(executor, lambda: recorder.closed)
    assert recorder.missing()['physical_feedback'] == 100


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_recorded_messages_read_back_equal(tmp_path: Path, storage: str) -> None:
    with isolated_context() as context:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'bag')), Parameter('storage', value=storage),
            Parameter('drain_timeout', value=0.2), Parameter('complete_timeout', value=1.0)])
        peer = rclpy.create_node('peer', context=context)
        energy = peer.create_publisher(msg.Energy, 'energy', loop_qos())
        status = peer.create_publisher(msg.TestStatus, 'test_status', status_qos())
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        executor.add_node(peer)
        sent: list[msg.Energy] = []
        try:
            _exchange(executor, recorder, energy, status, sent)
        finally:
            executor.shutdown()
            recorder.destroy_node()
            peer.destroy_node()

    store = typestore()
    with Reader(tmp_path / 'bag') as reader:
        assert reader.message_count == 101
        connection = next(c for c in reader.connections if c.topic == '/energy')
        messages = list(reader.messages(connections=[connection]))
    for (_, timestamp, raw), original in zip(messages, sent, strict=True):
        decoded = store.deserialize_cdr(raw, 'rtht_msgs/msg/Energy')
        assert timestamp == 1000 * 10**9 + original.step * 1_000_000  # stamped with the header time
        for name in ('step', 'e_physical', 'e_numerical', 'delta_e', 'damper_rate', 'damper_force', 'gain'):
            assert getattr(decoded, name) == getattr(original, name)
    bag = read_test_bag(tmp_path / 'bag')
    assert bag.final_status() == {'state': 2, 'step': 100, 'node': 'numerical', 'reason': '', 'total_steps': 100,
                                  'timing_mode': '', 'stamp': 1000 * 10**9 + 100_000_000}


def test_the_bag_closes_once_every_node_sent_its_last_timing_report_not_after_the_drain_timeout(
        tmp_path: Path) -> None:
    """Each node reports its timing once it sees the end; the recorder closes once every node that publishes
    ``timing`` has reported since the end, not ``drain_timeout`` (here 10 minutes) of quiet later. A report
    from before the end is not the last one."""
    from rtht_common.topics import LOOP_TOPICS

    with isolated_context() as context:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'bag')), Parameter('drain_timeout', value=600.0),
            Parameter('skip', value=[f'/{topic}' for topic in LOOP_TOPICS])])  # parts hold the loop topics
        nodes = {name: rclpy.create_node(name, context=context) for name in ('numerical', 'rig_sim')}
        timing = {name: node.create_publisher(msg.Timing, 'timing', status_qos()) for name, node in nodes.items()}
        status = nodes['numerical'].create_publisher(msg.TestStatus, 'test_status', status_qos())
        executor = SingleThreadedExecutor(context=context)
        for node in (recorder, *nodes.values()):
            executor.add_node(node)
        try:
            assert spin_until(executor, lambda: all(p.get_subscription_count() > 0 for p in timing.values()))
            timing['rig_sim'].publish(msg.Timing(node='rig_sim', periods=500))  # a periodic report
            assert spin_until(executor, lambda: recorder.counts['timing'] == 1)
            status.publish(msg.TestStatus(step=1000, total_steps=1000, state=msg.TestStatus.STATE_FINISHED,
                                          node='numerical'))
            timing['numerical'].publish(msg.Timing(node='numerical', periods=1000))
            assert spin_until(executor, lambda: recorder.counts['timing'] == 2)
            assert not spin_until(executor, lambda: recorder.closed, timeout=1.0)  # rig_sim's last is not in
            timing['rig_sim'].publish(msg.Timing(node='rig_sim', periods=1000))
            assert spin_until(executor, lambda: recorder.closed, timeout=60.0)
        finally:
            executor.shutdown()
            for node in (recorder, *nodes.values()):
                node.destroy_node()
    bag = read_test_bag(tmp_path / 'bag')
    assert bag.counts['timing'] == 3 and bag.final_status()['state'] == 2
