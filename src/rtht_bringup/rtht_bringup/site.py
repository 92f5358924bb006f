"""``site_a_node`` and ``site_b_node``: each site of a distributed test as one process
(``rtht run --composed --link``).

A distributed test couples two sites through the link (:mod:`rtht_link`): site A runs the numerical
substructure and the passivity controller, site B the transfer system and the rig. Run as a process a node,
the two sites make nine DDS deliveries a step between five processes on top of the link's; on a 2-core host
the latency piles up in their queues. Here each site is one process, its nodes joined by a
:class:`rtht_common.local.LocalBus`:

* **site A** (``site_a_node``): passivity, then numerical (its clock thread). ``numerical_state`` and
  ``passivity_damping`` go from node to node inside the process; ``displacement_demand`` goes to the link,
  and ``physical_feedback`` comes from it;
* **site B** (``site_b_node``): rig_sim, then transfer. ``actuator_command`` stays inside the process and
  ``physical_feedback`` reaches transfer there; the demand comes from the link and the feedback goes to it.

Each node keeps its parameters (``ros2 param set /site_a/passivity b 25.0``), topics, services, its part of
the bag (``record.part``) and its own scheduling, so a site's numbers are those of its nodes run apart: in
lockstep the bag equals the in-process reference loop with the link, sample for sample. The same executable
runs a site on its own host (``rtht run --link --composed --site A``, and ``--site B`` on the other).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from rtht_common.local import LocalBus
from rtht_common.process import run_nodes
from rtht_common.topics import ACTUATOR_COMMAND, NUMERICAL_STATE, PASSIVITY_DAMPING, PHYSICAL_FEEDBACK

#: The in-process edges of each site, and those of them a loop node outside reads too (the link).
SITE_EDGES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    'a': ((NUMERICAL_STATE, PASSIVITY_DAMPING), ()),
    'b': ((ACTUATOR_COMMAND, PHYSICAL_FEEDBACK), (PHYSICAL_FEEDBACK,)),
}


def site_nodes(site: str) -> list[Callable[[], Any]]:
    """The node factories of ``site`` ('a' or 'b') on one bus, in start order (the clock, numerical, last)."""
    from rtht_numerical.node import NumericalNode
    from rtht_passivity.node import PassivityNode
    from rtht_rig_sim.node import RigSimNode
    from rtht_transfer.node import TransferNode

    local, outside = SITE_EDGES[site]
    bus = LocalBus(local, outside=outside)
    classes: tuple[type, ...] = (PassivityNode, NumericalNode) if site == 'a' else (RigSimNode, TransferNode)
    return [lambda cls=cls: cls(bus=bus) for cls in classes]


def main_a(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_bringup site_a_node``: numerical and passivity in one process."""
    return run_nodes(site_nodes('a'), sys.argv if args is None else args)


def main_b(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_bringup site_b_node``: transfer and rig_sim in one process."""
    return run_nodes(site_nodes('b'), sys.argv if args is None else args)
