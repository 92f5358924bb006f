"""QoS of the loop topics and of ``test_status`` (see ROS-FROM-PYPI.md for the measured behaviour)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: History depth of the loop topics. Reliable delivery with transient-local
#: durability: a reader that matches late (start-up discovery races) still gets the
#: samples it missed, and a slow reader (the recorder) can lag this many samples
#: behind the loop before the writer would overwrite one.
LOOP_DEPTH = 20000


#: History depth of the loop topics in real time: 20 s at 1 kHz, 5 s at 4096 Hz, for the recorder to catch up.
REALTIME_DEPTH = 20000


def loop_qos(mode: str = 'lockstep', reliability: str = 'reliable') -> QoSProfile:
    """QoS of the loop topics: reliable, transient local, keep last (20000 in both modes).

    ``reliability`` best_effort (realtime only; ``qos.reliability``): over a lossy network a
    reliable writer resends a lost sample after a heartbeat and its reader holds every later
    sample back until it arrives -- stalls of seconds at 1 % loss (``bench/lossy_link.py``) --
    while a best-effort reader just misses it and the loop holds the newest. In lockstep a
    lost sample stalls the loop, so best effort is refused there.

    Lockstep must not lose samples (a loss stalls the loop, which then aborts with a
    reason). In real time every node acts on the newest sample, so the depth only bounds
    how far the recorder may lag; keep-last never blocks a writer, so a slow reader
    costs the loop nothing. Reliable in both modes on one host: in ``bench/realtime.py``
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
        depth=REALTIME_DEPTH if mode == 'realtime' else LOOP_DEPTH,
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
