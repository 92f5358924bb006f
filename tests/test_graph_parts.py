"""Integration: the loop as an outside reader sees it, now that each process records its own samples.

DDS carries what someone reads: a reader that joins mid-test gets the present (the writers keep a
quarter of a second of history, not the whole test), and a reliable reader matched before the
start gets every step, even of ``energy``, which no node of the loop reads (published only while a
reader is matched). The bag is the parts' (``rtht_common.bagfile``), whatever the readers do.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rtht_analysis.bag import read_test_bag
from rtht_common.qos import status_qos, writer_depth
from rtht_common.testing import isolated_context
from rtht_msgs.msg import Energy, PhysicalFeedback, TestStatus

pytestmark = pytest.mark.graph

#: What ``ros2 topic echo`` asks for on a topic whose writers are reliable and transient local.
ECHO_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _rtht_run(out: Path, *sets: str, composed: bool = False) -> subprocess.Popen[str]:
    command = ['rtht', 'run', *(['--composed'] if composed else []), '--out', str(out),
               '--set', 'numerical.excitation.type=sine',
               '--set', 'numerical.excitation.amplitude=5.0', '--set', 'numerical.status_interval=100']
    for item in sets:
        command += ['--set', item]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _spin_until(executor: Any, condition: Any, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        executor.spin_once(timeout_sec=0.05)


def test_a_reader_that_joins_mid_test_gets_the_present_not_the_start(tmp_path: Path) -> None:
    process = _rtht_run(tmp_path / 'run', 'numerical.duration=120.0')
    try:
        with isolated_context() as context:
            from rclpy import create_node

            node = create_node('late_reader', context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            running: list[int] = []
            node.create_subscription(TestStatus, 'test_status', lambda msg: running.append(int(msg.step))
                                     if msg.state == TestStatus.STATE_RUNNING else None, status_qos())
            _spin_until(executor, lambda: running and max(running) >= 3000, 180.0, 'step 3000 of the test')
            present = max(running)
            samples: list[int] = []
            node.create_subscription(PhysicalFeedback, 'physical_feedback', lambda msg: samples.append(int(msg.step)),
                                     ECHO_QOS)
            _spin_until(executor, lambda: samples, 30.0, 'a first sample')
            # the writer's history: a quarter of a second of samples, and a status every 100 steps
            assert samples[0] >= present - writer_depth(1000.0) - 100, (samples[0], present)
            node.destroy_node()
    finally:
        os.killpg(process.pid, signal.SIGINT)
        process.communicate(timeout=120)
    bag = read_test_bag(tmp_path / 'run' / 'bag')
    assert bag.traces['physical_feedback']['step'].tolist() == list(range(bag.counts['physical_feedback']))


@pytest.mark.parametrize('composed', [False, True])
def test_a_reliable_reader_matched_before_the_start_gets_every_step(tmp_path: Path, composed: bool) -> None:
    """``energy`` (which no node of the loop reads: on DDS only for a reader) and ``physical_feedback``,
    separate nodes and composed (where every reader of the loop topics is outside the process)."""
    with isolated_context() as context:
        from rclpy import create_node

        node = create_node('outside_reader', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        energy: list[int] = []
        feedback: list[int] = []
        node.create_subscription(Energy, 'energy', lambda msg: energy.append(int(msg.step)), qos)
        node.create_subscription(PhysicalFeedback, 'physical_feedback', lambda msg: feedback.append(int(msg.step)),
                                 qos)
        process = _rtht_run(tmp_path / 'run', 'numerical.duration=3.0', composed=composed)
        try:
            _spin_until(executor, lambda: process.poll() is not None, 300.0, 'the test to end')
            _spin_until(executor, lambda: len(energy) >= 3000 and len(feedback) >= 3000, 10.0,
                        f'the last samples (energy {len(energy)}: {energy[:3]}..{energy[-3:]}, feedback '
                        f'{len(feedback)}: {feedback[:3]}..{feedback[-3:]})')
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
            _, stderr = process.communicate(timeout=120)
        assert process.returncode == 0, stderr
        node.destroy_node()
    assert energy == list(range(3000)) and feedback == list(range(3000))
    bag = read_test_bag(tmp_path / 'run' / 'bag')
    assert bag.counts['energy'] == bag.counts['physical_feedback'] == 3000
    assert re.search(r'"short_parts": \{\}', (tmp_path / 'run' / 'summary.json').read_text())
