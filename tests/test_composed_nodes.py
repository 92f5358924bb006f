"""The composed process's nodes in one process: one ``test_status`` subscription for the four of them.

Each subscription of the composed process took each status on the executor thread, holding the GIL that the
clock thread waits for; the numerical node's subscription now hands each status on to the other three nodes.
"""

from __future__ import annotations

import os

import rclpy
from rclpy.executors import SingleThreadedExecutor

from rtht_bringup.composed import ComposedLoop, FrameWriter
from rtht_common.qos import status_qos
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs.msg import TestStatus
from rtht_numerical.node import NumericalNode
from rtht_passivity.node import PassivityNode
from rtht_rig_sim.node import RigSimNode
from rtht_transfer.node import TransferNode


def test_an_abort_heard_by_the_numerical_node_ends_the_test_for_every_node_of_the_process() -> None:
    read_fd, write_fd = os.pipe()
    with isolated_context() as context:
        rig, passivity, transfer = (RigSimNode(context=context, intra_process=True),
                                    PassivityNode(context=context, intra_process=True),
                                    TransferNode(context=context, intra_process=True))
        numerical = NumericalNode(context=context, intra_process=True)
        ComposedLoop(numerical, transfer, rig, passivity, FrameWriter(write_fd))
        operator = rclpy.create_node('operator', context=context)
        statuses = operator.create_publisher(TestStatus, 'test_status', status_qos())
        executor = SingleThreadedExecutor(context=context)
        for node in (rig, passivity, transfer, numerical, operator):
            executor.add_node(node)
        try:
            # one reader of test_status in the composed process (the numerical node's), beside the operator's none
            assert spin_until(executor, lambda: operator.count_subscribers('test_status') == 1)
            executor.spin_once(timeout_sec=0.2)
            assert operator.count_subscribers('test_status') == 1
            statuses.publish(TestStatus(state=TestStatus.STATE_ABORTED, node='operator', reason='emergency stop'))
            assert spin_until(executor, lambda: rig.stopped and passivity.stopped and transfer.stopped)
            assert numerical.state == numerical.ABORTED and numerical.reason == 'operator: emergency stop'
            assert rig.core.safe_state  # the rig heard it too: it holds its safe state
        finally:
            executor.shutdown()
            for node in (rig, passivity, transfer, numerical, operator):
                node.destroy_node()
            os.close(read_fd)
            os.close(write_fd)
