"""rosbag2 bags of hybrid tests, written and read with the pure-Python ``rosbags``.

The recorder stores the CDR bytes exactly as they crossed DDS, timestamped with
the header stamp (test start + step / rate), so a bag is an evenly sampled record
of the loop. :func:`read_test_bag` returns numpy traces by topic and field, plus
the ``test_status`` messages.
"""

from __future__ import annotations

import json
import operator
import sqlite3
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader

from rtht_analysis.metrics import peak_figures
from rtht_common import cdr
from rtht_common.bagfile import (
    PARTS_KEY,
    custom_data,
    database_of,
    load_metadata,
    parts_directory,
    typestore,
)
from rtht_common.errors import RthtError, yaml_error_text
from rtht_common.timing import TIMING_FIELDS
from rtht_common.topics import FIELDS


@dataclass
class TestBag:
    """Content of a test bag: traces[topic][field] arrays (plus ``step`` and ``stamp``, int ns).

    ``traces`` is the loop as the recorder's site saw it (site A in a distributed test; a
    topic that site does not carry, ``actuator_command``, comes from the site that does).
    ``far`` holds the other sites' own traces by namespace, and ``link_events`` what the
    link did to each sample (``topic``, ``step``, ``fate``, ``delay`` arrays). ``counts`` are
    keyed by topic name, the other sites' as ``/namespace/topic``.
    """

    __test__ = False

    path: Path
    traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    statuses: list[dict[str, Any]] = field(default_factory=list)
    timings: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    far: dict[str, dict[str, dict[str, np.ndarray]]] = field(default_factory=dict)
    link_events: dict[str, np.ndarray] = field(default_factory=dict)
    #: node -> the steps whose period overran, and the steps that used a late input (real time).
    overrun_steps: dict[str, list[int]] = field(default_factory=dict)
    late_steps: dict[str, list[int]] = field(default_factory=dict)
    #: A linear model's every DOF from ``numerical_state``: ``step``, ``x`` and ``v`` (rows by step, columns by
    #: DOF); empty for the single-DOF model.
    dofs: dict[str, np.ndarray] = field(default_factory=dict)
    #: The ``custom_data`` of the bag's metadata (``rtht.namespace``; ``rtht.closed``: why the recorder closed it).
    custom: dict[str, str] = field(default_factory=dict)

    def final_status(self) -> dict[str, Any] | None:
        """The first FINISHED or ABORTED status, else None (test cut short)."""
        for status in self.statuses:
            if status['state'] in (2, 3):
                return status
        return None


def _basename(topic: str) -> str:
    return topic.rsplit('/', 1)[-1]


class BagError(RthtError):
    """A bag is missing, unreadable or not a hybrid-test bag; the message says which and why."""


def bag_path(path: Path) -> Path:
    """The bag of ``path``: itself, or the ``bag/`` of a run folder (what ``rtht run --out`` leaves, or
    only its parts, which :func:`read_test_bag` merges)."""
    path = Path(path)
    if not (path / 'metadata.yaml').is_file() and ((path / 'bag' / 'metadata.yaml').is_file()
                                                   or parts_directory(path / 'bag').is_dir()):
        return path / 'bag'
    return path


def read_test_bag(path: Path) -> TestBag:
    """Read a bag written by ``rtht run`` or the recorder (any namespace); :class:`BagError` when it cannot.

    A bag whose parts were never merged (``rtht run`` itself was killed, its processes closed their
    parts) is merged first (:func:`merge_parts`)."""
    path = Path(path)
    if not (path / 'metadata.yaml').is_file() and parts_directory(path).is_dir():
        merge_parts(path, storage='sqlite3')
    if not (path / 'metadata.yaml').is_file():
        what = 'does not exist' if not path.exists() else 'has no metadata.yaml (not a closed rosbag2 bag)'
        raise BagError(f'bag {path} {what}')
    document = _check_metadata(path)
    try:
        return _read(path, custom_data(path, document))
    except Exception as error:  # noqa: BLE001 - rosbags, sqlite3 and CDR errors alike: one clear line
        text = ' '.join(str(error).split())
        raise BagError(f'bag {path} cannot be read: {type(error).__name__}: {text}') from error


def _check_metadata(path: Path) -> Any:
    """The document of ``metadata.yaml``; :class:`BagError` naming the file and line when it is not YAML, or not
    rosbag2's (a mapping under ``rosbag2_bagfile_information``): rosbags would fail on it with a bare
    ``AttributeError``."""
    import yaml

    metadata = path / 'metadata.yaml'
    try:
        content = load_metadata(metadata.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise BagError(f'bag {path} cannot be read: {metadata}: {error}') from error
    except yaml.YAMLError as error:
        raise BagError(f'bag {path} cannot be read: {metadata}, {yaml_error_text(error)}') from error
    information = content.get('rosbag2_bagfile_information') if isinstance(content, dict) else None
    if not isinstance(information, dict):
        raise BagError(f'bag {path} cannot be read: {metadata} is not rosbag2 metadata (it needs a mapping '
                       'rosbag2_bagfile_information: with the bag\'s version, storage and files)')
    return content


def _table(rows: list[tuple[float, ...]], stamps: list[int], columns: tuple[str, ...]) -> dict[str, np.ndarray]:
    names = ('step',) + columns
    table = np.array(rows, dtype=float).reshape(-1, len(names))
    order = np.argsort(table[:, 0], kind='stable')
    table = table[order]
    traces = {name: table[:, i] for i, name in enumerate(names)}
    # Integer ns: an epoch stamp (~1.8e18 ns) does not fit a float64 exactly.
    traces['stamp'] = np.array(stamps, dtype=np.int64).reshape(-1)[order]
    return traces


#: Bytes ``rtht_msgs/Energy`` gained with ``carried_energy`` (one float64 at the end, 8-aligned).
_ENERGY_GROWTH = 8


def deserialize(store: Any, raw: bytes, msgtype: str) -> Any:
    """A sample of ``msgtype`` from its CDR bytes; an ``Energy`` sample of a bag recorded before
    ``carried_energy`` existed reads with it 0 (the field is the message's last, a float64: the old
    bytes and eight zero bytes are the new message)."""
    try:
        return store.deserialize_cdr(raw, msgtype)
    except Exception:
        if msgtype != 'rtht_msgs/msg/Energy':
            raise
        return store.deserialize_cdr(bytes(raw) + bytes(_ENERGY_GROWTH), msgtype)


def _row_decoder(store: Any, msgtype: str, columns: tuple[str, ...]) -> Any:
    """A function from a loop sample's CDR bytes to its row: ``step`` and ``columns`` (numbers), then its
    ``dof_x`` and ``dof_v`` for a ``NumericalState``. :func:`rtht_common.cdr.values_reader` reads them,
    about 15x faster than rosbags' decoder (what a 1 s test's summary spent most of its time on); bytes it
    does not read (another encoding, an ``Energy`` of before ``carried_energy``) go to :func:`deserialize`."""
    name = msgtype.rsplit('/', 1)[-1]
    names = ('step', *columns, *(('dof_x', 'dof_v') if name == 'NumericalState' else ()))

    def slow(raw: bytes) -> tuple[Any, ...]:
        msg = deserialize(store, raw, msgtype)
        return tuple(getattr(msg, field, ()) for field in names)

    if not msgtype.startswith('rtht_msgs/') or not cdr.reads(name):
        return slow
    fast = cdr.values_reader(name)
    order = cdr.field_names(name)
    pick = operator.itemgetter(*(order.index(field) for field in names))

    def decode(raw: bytes) -> tuple[Any, ...]:
        try:
            return pick(fast(raw))
        except (cdr.Unsupported, struct.error, ValueError):
            return slow(raw)

    return decode


def _read(path: Path, custom: dict[str, str]) -> TestBag:
    store = typestore()
    bag = TestBag(path=path)
    Rows = dict[str, list[tuple[float, ...]]]
    rows: dict[str, Rows] = {}
    stamps: dict[str, dict[str, list[int]]] = {}
    events: list[tuple[str, int, int, float]] = []
    dof_rows: list[tuple[int, np.ndarray, np.ndarray]] = []
    bag.custom = custom
    with Reader(path) as reader:
        home = (custom.get('rtht.namespace') or '').rstrip('/')
        namespaces = {connection.topic.rsplit('/', 1)[0] for connection in reader.connections}
        if 'rtht.namespace' not in custom and len(namespaces) == 1:
            home = namespaces.pop()  # a bag of one site

        def site(topic: str) -> str:
            namespace = topic.rsplit('/', 1)[0]
            return '' if namespace == home else namespace

        # connection id -> its topic's name, its site, and for a loop topic its row decoder, rows and stamps
        plan: dict[int, tuple[str, str, Any, list[Any], list[int]]] = {}
        for connection in reader.connections:
            name, where = _basename(connection.topic), site(connection.topic)
            key = name if not where else f'{where}/{name}'
            bag.counts[key] = bag.counts.get(key, 0) + connection.msgcount
            if name in FIELDS:
                plan[connection.id] = (name, where, _row_decoder(store, connection.msgtype, FIELDS[name]),
                                       rows.setdefault(where, {}).setdefault(name, []),
                                       stamps.setdefault(where, {}).setdefault(name, []))
            else:
                plan[connection.id] = (name, where, None, [], [])
        dof_width = len(FIELDS['numerical_state']) + 1
        for connection, timestamp, raw in reader.messages():
            topic, where, decode, topic_rows, topic_stamps = plan[connection.id]
            if decode is not None:
                row = decode(raw)
                if topic == 'numerical_state':
                    if not where and len(row[dof_width]):
                        dof_rows.append((int(row[0]), np.asarray(row[dof_width], dtype=float),
                                         np.asarray(row[dof_width + 1], dtype=float)))
                    row = row[:dof_width]
                topic_rows.append(row)  # floats in _table
                topic_stamps.append(timestamp)
                continue
            msg = deserialize(store, raw, connection.msgtype)
            if topic == 'test_status':
                if not where:
                    bag.statuses.append({'state': int(msg.state), 'step': int(msg.step), 'node': msg.node,
                                         'reason': msg.reason, 'total_steps': int(msg.total_steps),
                                         'timing_mode': msg.timing_mode, 'stamp': timestamp})
            elif topic == 'timing':
                if not where:
                    bag.timings.append({'node': msg.node, **{name: getattr(msg, name) for name in TIMING_FIELDS}})
                    bag.overrun_steps.setdefault(msg.node, []).extend(int(k) for k in msg.overrun_steps)
                    bag.late_steps.setdefault(msg.node, []).extend(int(k) for k in msg.late_steps)
            elif topic == 'link_events':
                events.append((msg.topic, int(msg.step), int(msg.fate), float(msg.delay)))
    rows = {where: {topic: held for topic, held in of.items() if held} for where, of in rows.items()}
    rows = {where: of for where, of in rows.items() if of}  # a topic of no sample is not a site's
    for where in rows:
        traces = {topic: _table(rows[where][topic], stamps[where][topic], FIELDS[topic]) for topic in rows[where]}
        if where:
            bag.far[where] = traces
    for topic, columns in FIELDS.items():
        if topic in rows.get('', {}):
            bag.traces[topic] = _table(rows[''][topic], stamps[''][topic], columns)
        else:  # not carried by the recorder's site: the site that does carry it
            source = next((far for far in bag.far.values() if topic in far), None)
            bag.traces[topic] = source[topic] if source is not None else _table([], [], columns)
    if dof_rows:
        dof_rows.sort(key=lambda row: row[0])
        bag.dofs = {'step': np.array([row[0] for row in dof_rows], dtype=np.int64),
                    'x': np.vstack([row[1] for row in dof_rows]), 'v': np.vstack([row[2] for row in dof_rows])}
    if events:
        bag.link_events = {'topic': np.array([e[0] for e in events]),
                           'step': np.array([e[1] for e in events], dtype=np.int64),
                           'fate': np.array([e[2] for e in events], dtype=np.int64),
                           'delay': np.array([e[3] for e in events], dtype=float)}
    return bag


def link_block(bag: TestBag) -> dict[str, Any]:
    """What the link did, per relayed topic (``summary.json``'s ``link``; empty without a link):
    samples, dropped, retransmitted, and the one-way delay's mean and maximum (s)."""
    events = bag.link_events
    block: dict[str, Any] = {}
    for topic in sorted(set(events.get('topic', np.array([])).tolist())):
        mask = events['topic'] == topic
        fate, delay = events['fate'][mask], events['delay'][mask]
        arrived = delay[fate != 1]
        block[topic] = {'samples': int(mask.sum()), 'dropped': int((fate == 1).sum()),
                        'retransmitted': int((fate == 2).sum()),
                        'delay_mean_s': float(arrived.mean()) if arrived.size else 0.0,
                        'delay_max_s': float(arrived.max()) if arrived.size else 0.0}
    return block


#: ``custom_data`` ``rtht.closed`` of a bag the recorder closed before the test ended (Ctrl-C, SIGTERM).
CLOSED_BEFORE_END = 'before the test ended'
#: The recorder's part of a bag (``<bag>.parts/recorder``): test_status, timing and what no process's part holds.
RECORDER = 'recorder'


def merge_parts(bag: Path, *, storage: str, interrupted: bool = False, site_only: bool = False) -> bool:
    """Merge the parts of ``bag`` into it (once: an existing ``bag`` is left as it is) and remove them;
    whether ``bag`` exists afterwards. Without the recorder's part (it never started, or died before
    opening its bag) there is no test_status to tell the test by: no bag. ``interrupted``: the run was
    interrupted, so a recorder's part its process could not close is marked so (as the recorder marks
    the one it closes). ``site_only``: this run starts no recorder (one site of a distributed test on a
    host of its own): its processes' parts are its bag. :class:`BagError` when they cannot be merged
    (the parts are left as they are)."""
    from rtht_common.bagfile import merge

    if (bag / 'metadata.yaml').is_file():
        return True
    directory = parts_directory(bag)
    if not directory.is_dir():
        return False
    recorder = directory / RECORDER
    others = sorted(path for path in directory.iterdir() if path.is_dir() and path.name != RECORDER
                    and database_of(path).is_file())
    has_recorder = database_of(recorder).is_file()
    if not has_recorder and not (site_only and others):  # site B alone: a bag of its own parts
        return False
    if not has_recorder:
        custom: dict[str, str] = {}
    elif (recorder / 'metadata.yaml').is_file():
        custom = custom_data(recorder)
    else:
        custom = {'rtht.recovered': 'true', **({'rtht.closed': CLOSED_BEFORE_END} if interrupted else {})}
    import shutil

    if bag.exists():  # a merge cut short: the parts are still whole
        shutil.rmtree(bag)
    try:
        merge([*([recorder] if has_recorder else []), *others], bag, storage=storage, custom=custom)
    except (ValueError, OSError, sqlite3.Error) as error:
        shutil.rmtree(bag, ignore_errors=True)
        raise BagError(f'the parts of {bag} ({directory}) cannot be merged: {error}') from error
    shutil.rmtree(directory)
    return True


def summarise_bag(bag: TestBag) -> dict[str, Any]:
    """Outcome, reason, completed steps, peak |x_P| and max delta_e of a test bag.

    A bag without a final ``test_status`` holds part of a test: ``interrupted`` when its recorder
    was stopped before the end (Ctrl-C or SIGTERM: it says so in the bag's metadata), ``incomplete``
    when it was cut short otherwise (a recorder killed, its bag recovered). Neither is
    ``bag_complete``; ``steps`` is what it holds and ``total_steps`` what the test was to run (the
    numerical node announces it when the test starts).
    """
    final = bag.final_status()
    if final is None and bag.custom.get('rtht.closed') == CLOSED_BEFORE_END:
        outcome, reason = 'interrupted', 'the recording was stopped before the test ended (Ctrl-C or SIGTERM)'
    elif final is None:
        outcome, reason = 'incomplete', 'the bag has no final test_status (recording cut short)'
    else:
        outcome = 'finished' if final['state'] == 2 else 'aborted'
        reason = final['reason'] if outcome == 'aborted' else ''
        if outcome == 'aborted' and final['node']:
            reason = f'{final["node"]}: {reason}'
    steps = int(bag.traces['energy']['delta_e'].size)
    timing = timing_block(bag)
    if final is None:
        complete = False  # part of a test, however consistent its topics
    elif timing.get('mode') == 'realtime':
        # Each node samples on its own schedule: no topic carries exactly one message a step.
        complete = True
    else:
        complete = all(bag.traces[topic]['step'].size >= steps for topic in FIELDS) and all(
            traces[topic]['step'].size >= steps for traces in bag.far.values() for topic in traces)
    lockstep = timing.get('mode', 'lockstep') != 'realtime'
    parts = json.loads(bag.custom[PARTS_KEY]) if PARTS_KEY in bag.custom else {}
    # the steps the test ran: its final status says; a bag without one, its longest loop topic
    ran = int(final['step']) if final is not None else max(
        (int(bag.traces[topic]['step'].size) for topic in FIELDS if topic in bag.traces), default=0)
    short = short_parts(parts, ran, lockstep=lockstep)
    return {
        'bag_complete': complete and not short,
        'outcome': outcome,
        'reason': reason,
        'steps': steps,
        'total_steps': planned_steps(bag),
        'parts': {name: held['counts'] for name, held in parts.items()},
        'produced': {name: held['produced'] for name, held in parts.items() if held.get('produced') is not None},
        'short_parts': short,
        **peak_figures(bag.traces, reason),
        'counts': dict(bag.counts),
        'timing': timing,
        **({'link': link_block(bag)} if bag.link_events else {}),
    }


def short_parts(parts: dict[str, Any], steps: int | None, *, lockstep: bool) -> dict[str, dict[str, Any]]:
    """The parts of a merged bag (``rtht.parts``: name -> counts and whether it was recovered) that hold
    less than the test made: each recovered part (its process was killed: what it made after its last
    commit is lost) with how many samples of each of its topics it lacks against ``steps`` (the steps
    the test ran), and in lockstep (one sample a step on every topic) any part that lacks more than the
    one sample of a step in flight; and any part that holds less than its process counted it made
    (``produced``: in real time a node makes a sample for each input that reached it, which a lossy
    link makes fewer than the steps). The recorder's part is judged by the bag's completeness."""
    short: dict[str, dict[str, Any]] = {}
    for name, held in parts.items():
        if name == 'recorder':
            continue
        made = held.get('produced')
        if made is not None and any(held['counts'].get(topic, 0) < count for topic, count in made.items()):
            short[name] = {'recovered': False, 'short_by': {topic: count - held['counts'].get(topic, 0)
                                                           for topic, count in made.items()
                                                           if held['counts'].get(topic, 0) < count}}
            continue
        missing = {topic: steps - count for topic, count in held['counts'].items()
                   if steps is not None and count < steps}
        if held['recovered'] or (lockstep and any(count > 1 for count in missing.values())):
            short[name] = {'recovered': bool(held['recovered']), 'short_by': missing}
    return short


def planned_steps(bag: TestBag) -> int | None:
    """The steps the test was to run: the final status's ``total_steps``, else the last status that
    announced one (RUNNING, from the numerical node); None when no status did."""
    final = bag.final_status()
    if final is not None and final['total_steps']:
        return int(final['total_steps'])
    announced = [int(status['total_steps']) for status in bag.statuses if status['total_steps']]
    return announced[-1] if announced else None


def timing_block(bag: TestBag) -> dict[str, Any]:
    """The ``timing`` block of ``summary.json``: the clock's figures, late samples of every node,
    the link's measured one-way delay (a distributed test; the loop latency, a round trip on
    the numerical node's clock, includes it twice) and each node's last report (``nodes``).
    Empty for a bag without timing messages."""
    last: dict[str, dict[str, Any]] = {}
    for report in bag.timings:
        last[report['node']] = report
    clock = last.get('numerical')
    if clock is None:
        return {}
    periods = int(clock['periods'])
    return {
        'mode': clock['mode'], 'rate_hz': float(clock['rate']), 'periods': periods,
        'overruns': int(clock['overruns']),
        'overrun_fraction': int(clock['overruns']) / periods if periods else 0.0,
        'late_samples': sum(int(report['late_samples']) for report in last.values()),
        'period_jitter_p99_ms': float(clock['period_jitter_p99_ms']),
        'loop_latency_p50_ms': float(clock['loop_latency_p50_ms']),
        'loop_latency_p99_ms': float(clock['loop_latency_p99_ms']),
        'test_wall_time_s': float(clock['test_wall_time_s']),
        'steps_per_second': float(clock['steps_per_second']),
        **({'link_delay_p50_ms': float(last['link']['link_delay_p50_ms']),
            'link_delay_p99_ms': float(last['link']['link_delay_p99_ms']),
            'link_delay_max_ms': float(last['link']['link_delay_max_ms']),
            'link_dropped': int(last['link']['link_dropped'])} if 'link' in last else {}),
        # Which steps (the bag holds them all): the first few, for a reader of the summary.
        'first_overrun_steps': sorted(bag.overrun_steps.get('numerical', []))[:20],
        'first_late_steps': sorted({k for steps in bag.late_steps.values() for k in steps})[:20],
        'nodes': {node: {k: v for k, v in report.items() if k != 'node'} for node, report in sorted(last.items())},
    }
