"""The test's bag from its parts: where each process writes, the one bag at the end, and a short part.

``rtht run`` gives each loop process a part of its own (``record.part``) under ``<out>/bag.parts/``
and the recorder the rest (``recorder.skip``: the topics the parts hold), then merges them into
``<out>/bag`` once every process has ended (:func:`rtht_common.bagfile.merge`): the recorder's part
first (``test_status``, ``timing``, ``link_events``, what no part holds), then the others. A part
whose process was killed is taken up to its last commit, and the summary names it
(:func:`rtht_analysis.bag.short_parts`).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path

from rtht_common.topics import (
    ACTUATOR_COMMAND,
    DISPLACEMENT_DEMAND,
    ENERGY,
    NUMERICAL_STATE,
    PASSIVITY_DAMPING,
    PHYSICAL_FEEDBACK,
)

#: The loop topics each process publishes, and so writes into its part (``composed``: the loop publisher's).
PRODUCED: dict[str, tuple[str, ...]] = {
    'numerical': (DISPLACEMENT_DEMAND, NUMERICAL_STATE),
    'transfer': (ACTUATOR_COMMAND,),
    'rig_sim': (PHYSICAL_FEEDBACK,),
    'passivity': (PASSIVITY_DAMPING, ENERGY),
}
PRODUCED['composed'] = tuple(topic for topics in PRODUCED.values() for topic in topics)
#: The recorder's own part.
RECORDER = 'recorder'


def parts_directory(bag: Path) -> Path:
    """Where the parts of ``bag`` are written while the test runs: ``<bag>.parts``."""
    return bag.with_name(f'{bag.name}.parts')


def plan_parts(bag: Path, nodes: Mapping[str, str], *, composed: bool) -> tuple[dict[str, Path], list[str]]:
    """The part of each process that writes one, and the topics (fully qualified) they hold.

    ``nodes``: node name -> its namespace, for the nodes this run starts that publish loop topics
    (a third-party rig driver or the link is left out: the recorder records what they publish).
    Composed, the numerical node's part is the whole loop's (its publisher process writes it)."""
    directory = parts_directory(bag)
    parts: dict[str, Path] = {}
    held: list[str] = []
    for node, namespace in nodes.items():
        if composed and node != 'numerical':
            continue
        kind = 'composed' if composed else node
        if kind not in PRODUCED:
            continue
        parts[node] = directory / kind
        held += [f'{namespace.rstrip("/")}/{topic}' for topic in PRODUCED[kind]]
    return parts, held


def merge_parts(bag: Path, *, storage: str, interrupted: bool = False, site_only: bool = False) -> bool:
    """Merge the parts of ``bag`` into it (once: an existing ``bag`` is left as it is) and remove them;
    whether ``bag`` exists afterwards. Without the recorder's part (it never started, or died before
    opening its bag) there is no test_status to tell the test by: no bag. ``interrupted``: the run was
    interrupted, so a recorder's part its process could not close is marked so (as the recorder marks
    the one it closes). ``site_only``: this run starts no recorder (one site of a distributed test on a
    host of its own): its processes' parts are its bag."""
    from rtht_common.bagfile import database_of, merge

    if (bag / 'metadata.yaml').is_file():
        return True
    directory = parts_directory(bag)
    if not directory.is_dir():
        return False
    recorder = directory / RECORDER
    others = sorted(path for path in directory.iterdir() if path.is_dir() and path.name != RECORDER
                    and database_of(path).is_file())
    custom: dict[str, str] = {}
    if not database_of(recorder).is_file():
        if not site_only or not others:
            return False
        recorder_parts: list[Path] = []  # a site without the recorder (site B): a bag of its own parts
    elif (recorder / 'metadata.yaml').is_file():
        from rtht_common.bagfile import custom_data

        custom = custom_data(recorder)
    else:
        from rtht_analysis.bag import CLOSED_BEFORE_END

        custom = {'rtht.recovered': 'true', **({'rtht.closed': CLOSED_BEFORE_END} if interrupted else {})}
    if database_of(recorder).is_file():
        recorder_parts = [recorder]
    if bag.exists():  # a merge cut short: the parts are still whole
        shutil.rmtree(bag)
    merge([*recorder_parts, *others], bag, storage=storage, custom=custom)
    shutil.rmtree(directory)
    return True
