"""Parameters of the ``view`` node (pure declarations)."""

from __future__ import annotations

from rtht_common.params import ParamSpec

#: The graph's nodes whose run-time parameters the view offers, by default (relative to its namespace):
#: a one-site test's (``rtht run --view`` lists the nodes of the test it starts, ``link`` included).
DEFAULT_NODES = ['numerical', 'passivity', 'transfer', 'rig_sim']

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('host', '127.0.0.1', 'Address the Foxglove WebSocket server binds to (127.0.0.1: this machine only; '
              '0.0.0.0 exposes it to the network: anyone who reaches the port can then steer and stop the test '
              'unless read_only)'),
    ParamSpec('port', 8765, 'TCP port of the Foxglove WebSocket server (0: any free port, printed at start)',
              minimum=0, maximum=65535, integer=True),
    ParamSpec('rate', 100.0, 'Send each loop topic at most this often, on the test timeline (0: every sample); '
              'test_status and timing are always sent whole', 'Hz', minimum=0.0, maximum=100000.0),
    ParamSpec('read_only', False, 'Refuse every parameter set and the abort from the view (watch only)'),
    ParamSpec('backlog', 1024, 'Messages queued per client at most; a client that does not read loses the oldest '
              '(memory stays bounded)', minimum=16, maximum=1_000_000, integer=True),
    ParamSpec('nodes', list(DEFAULT_NODES), 'Nodes whose run-time parameters the view offers as <node>.<parameter> '
              '(names relative to the view\'s namespace, or absolute). The view announces READY for the start '
              'handshake once it has the parameters of each; a node that is not running is offered when it comes'),
    ParamSpec('parameter_timeout', 2.0, 'How long a set from the view waits for the owning node\'s answer', 's',
              minimum=0.0, exclusive_minimum=True, maximum=60.0),
)
