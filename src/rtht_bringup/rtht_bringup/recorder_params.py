"""Parameters of the ``recorder`` node (pure, no rclpy)."""

from __future__ import annotations

from rtht_common.params import ParamSpec, reliability_spec

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('output', '', 'Directory of the bag to write (must not exist yet)'),
    ParamSpec('storage', 'sqlite3', 'rosbag2 storage plugin', choices=('sqlite3', 'mcap')),
    ParamSpec('drain_timeout', 0.5, 'After the test ends, close the bag once no message came for this long',
              's', minimum=0.0, exclusive_minimum=True),
    ParamSpec('complete_timeout', 15.0,
              'After the test ends, wait at most this long for every loop topic to have all its samples', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('stop_on_end', True, 'Exit once the bag is closed after the end of the test'),
    ParamSpec('far_namespaces', [''], 'Namespaces of the other sites of a distributed test (e.g. /site_b): their '
              'loop topics are recorded too, and the link\'s link_events, when no part holds them (empty: one site)'),
    ParamSpec('flush_interval', 1.0, 'sqlite3 storage: commit what was recorded this often, so a recorder killed '
              'mid-test loses at most this much (rtht run recovers the rest; mcap is written at close only)', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('poll_interval', 0.005, 'Take the loop samples that arrived this often (no callback per sample; the '
              'middleware holds up to the loop QoS depth meanwhile)', 's', minimum=0.0, exclusive_minimum=True,
              maximum=1.0),
    ParamSpec('skip', [''], 'Topics (fully qualified) that a part of the bag holds -- written by the process that '
              'publishes them (record.part) -- so the recorder neither subscribes to them nor writes them (empty: '
              'it records every topic of its site)'),
    reliability_spec(),
)
