"""QoS of the loop topics and of ``test_status`` (see ROS-FROM-PYPI.md for the measured behaviour)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: History depth of the loop topics. Reliable delivery with transient-local
#: durability: a reader that matches late (start-up discovery races) still gets the
#: samples it missed, and a slow reader (the recorder) can lag this many samples
#: behind the loop before the writer would overwrite one.
LOOP_DEPTH = 20000


def loop_qos(depth: int = LOOP_DEPTH) -> QoSProfile:
    """QoS of every lockstep topic: reliable, transient local, keep last ``depth``.

    Reliable because lockstep must not lose samples (a loss stalls the loop, which
    then aborts with a reason); on a lossy link each lost packet costs a Fast DDS
    heartbeat period (~3 s, see ROS-FROM-PYPI.md), which the stall timeout must
    exceed.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def status_qos() -> QoSProfile:
    """QoS of ``test_status``: reliable and transient local, so late joiners see the state."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
