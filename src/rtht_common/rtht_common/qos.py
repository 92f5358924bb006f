"""QoS of the loop topics and of ``test_status`` (see ROS-FROM-PYPI.md for the measured behaviour)."""

from __future__ import annotations

import math

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: History depth of a loop topic's *readers*: samples wait there until the node takes them, so a reader
#: that is busy for a while loses none (a reader's depth plays no part in late joining).
READER_DEPTH = 20000
#: Seconds of samples a loop topic's *writer* keeps (:func:`writer_depth`).
WRITER_HISTORY = 0.25
#: At least this many, whatever the rate: a lockstep edge has one or two samples in flight.
MIN_WRITER_DEPTH = 16


def writer_depth(rate: float) -> int:
    """History depth of a loop topic's writer at ``rate`` Hz: a quarter of a second of samples.

    The history is what the writer resends: to a reader of the loop that it matched after it
    published (start-up discovery: transient-local durability hands the reader the samples it
    missed, and a lockstep edge has at most two in flight), and to a reliable reader that lags
    (``ros2 topic echo``, a user's subscriber: it may fall this far behind without losing a sample).
    It is also what a reader that joins mid-test gets first: with 0.25 s of history its first sample
    is at most a quarter of a second older than the test's present (``ros2 topic echo --once`` prints
    now, not the start of the test). The recorder reads no sample a part of the bag holds
    (:mod:`rtht_common.bagfile`), so no deeper history is needed for it; the topics it still reads
    (a third-party rig driver's, the link's relayed copies) it takes every ``poll_interval`` (5 ms).
    """
    return max(MIN_WRITER_DEPTH, math.ceil(WRITER_HISTORY * rate))


def loop_qos(mode: str = 'lockstep', reliability: str = 'reliable', *, rate: float | None = None) -> QoSProfile:
    """QoS of the loop topics: reliable, transient local, keep last -- a writer's :func:`writer_depth` of
    ``rate`` (give it for a publisher), a reader's :data:`READER_DEPTH` (``rate`` None).

    ``reliability`` best_effort (realtime only; ``qos.reliability``): over a lossy network a
    reliable writer resends a lost sample after a heartbeat and its reader holds every later
    sample back until it arrives -- stalls of seconds at 1 % loss (``bench/lossy_link.py``) --
    while a best-effort reader just misses it and the loop holds the newest. In lockstep a
    lost sample stalls the loop, so best effort is refused there.

    Lockstep must not lose samples (a loss stalls the loop, which then aborts with a
    reason). In real time every node acts on the newest sample; keep-last never blocks a
    writer, so a slow reader costs the loop nothing. Reliable in both modes on one host: in ``bench/realtime.py``
    best effort was only 1.18x faster through a 4-process ring, and with reliable
    delivery the recorder misses nothing. On a lossy link each lost packet costs a Fast DDS
    heartbeat period (~3 s, see ROS-FROM-PYPI.md) -- the distributed issue's business.
    The same durability in both modes keeps a recorder of either mode compatible.
    """
    if reliability == 'best_effort' and mode != 'realtime':
        from rtht_common.errors import ConfigError

        raise ConfigError('qos.reliability best_effort needs timing.mode realtime: in lockstep a lost sample '
                          'stalls the loop (set *.timing.mode=realtime, or keep qos.reliability reliable)')
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=READER_DEPTH if rate is None else writer_depth(rate),
        reliability=ReliabilityPolicy.BEST_EFFORT if reliability == 'best_effort' else ReliabilityPolicy.RELIABLE,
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
