"""The test's bag from its parts: where each process writes, the one bag at the end, and a short part.

``rtht run`` gives each loop process a part of its own (``record.part``) under ``<out>/bag.parts/``
and the recorder the rest (``recorder.skip``: the topics the parts hold), then merges them into
``<out>/bag`` once every process has ended (:func:`rtht_analysis.bag.merge_parts`): the recorder's part
first (``test_status``, ``timing``, what no part holds), then the others. A part
whose process was killed is taken up to its last commit, and the summary names it
(:func:`rtht_analysis.bag.short_parts`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from rtht_common.bagfile import parts_directory
from rtht_common.topics import (
    ACTUATOR_COMMAND,
    DISPLACEMENT_DEMAND,
    ENERGY,
    LINK_EVENTS,
    NUMERICAL_STATE,
    PASSIVITY_DAMPING,
    PHYSICAL_FEEDBACK,
)
from rtht_link.config import CHANNELS

#: The topics each process publishes in its own namespace, and so writes into its part: the loop topics
#: (``composed``: the loop publisher's), and the link's ``link_events`` and the feedback it relays to its site.
PRODUCED: dict[str, tuple[str, ...]] = {
    'numerical': (DISPLACEMENT_DEMAND, NUMERICAL_STATE),
    'transfer': (ACTUATOR_COMMAND,),
    'rig_sim': (PHYSICAL_FEEDBACK,),
    'passivity': (PASSIVITY_DAMPING, ENERGY),
}
PRODUCED['composed'] = tuple(topic for topics in PRODUCED.values() for topic in topics)
PRODUCED['link'] = (LINK_EVENTS, *(topic for topic, direction in CHANNELS.items() if direction == 'in'))
#: What a process publishes in the far site's namespace (with a link): the demand the link relays there.
FAR_PRODUCED: dict[str, tuple[str, ...]] = {'link': tuple(topic for topic, direction in CHANNELS.items()
                                                          if direction == 'out')}


def plan_parts(bag: Path, nodes: Mapping[str, str], *, composed: bool,
               far: str | None = None) -> tuple[dict[str, Path], list[str]]:
    """The part of each process that writes one, and the topics (fully qualified) they hold.

    ``nodes``: node name -> its namespace, for the nodes this run starts that publish loop topics, and the link
    (a third-party rig driver is left out: the recorder records what it publishes).
    Composed, the numerical node's part is the whole loop's (its publisher process writes it). ``far``: the far
    site's namespace (with a link), where the link publishes the demand it relays."""
    directory = parts_directory(bag)
    parts: dict[str, Path] = {}
    held: list[str] = []
    for node, namespace in nodes.items():
        if composed and node not in ('numerical', 'link'):
            continue
        kind = 'composed' if composed else node
        if kind not in PRODUCED:
            continue
        parts[node] = directory / kind
        held += [f'{namespace.rstrip("/")}/{topic}' for topic in PRODUCED[kind]]
        if far is not None:
            held += [f'{far.rstrip("/")}/{topic}' for topic in FAR_PRODUCED.get(kind, ())]
    return parts, held
