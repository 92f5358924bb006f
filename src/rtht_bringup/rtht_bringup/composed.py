"""``composed_node``: the four loop nodes in one process, on one executor (``rtht run --composed``).

The nodes still exchange the same topics (DDS within the process); the executor is
:func:`rtht_common.process.make_executor`'s EventsExecutor, spun by ``spin_once`` (its
``spin()`` hangs in this rclpy build). Parameters come from the same params file, each node
reading its own section by name.
"""

from __future__ import annotations

from rtht_common.process import run_nodes
from rtht_numerical.node import NumericalNode
from rtht_passivity.node import PassivityNode
from rtht_rig_sim.node import RigSimNode
from rtht_transfer.node import TransferNode


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_bringup composed_node``."""
    return run_nodes([RigSimNode, PassivityNode, TransferNode, NumericalNode], args)
