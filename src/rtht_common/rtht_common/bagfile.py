"""The test's bag in parts: each process writes what it produces, and the parts become one rosbag2 bag.

A sample is recorded in the process that makes it (:class:`BagPart`): the numerical node writes
``displacement_demand`` and ``numerical_state``, the transfer node ``actuator_command``, the rig
``physical_feedback``, the passivity node ``energy`` and ``passivity_damping`` (the composed loop's
publisher process all six), each into its own part -- the same topics, CDR bytes and header
stamps the recorder wrote when it read them over DDS, which then carried every sample a second
time for the recorder alone; the link writes the samples it relays (as the far side gets them) and its
``link_events``. What no part holds (``test_status``, ``timing``, a third-party rig driver's feedback,
what a node started without a part publishes) the recorder still records.

A part is a rosbag2 sqlite3 bag of its own: the loop's thread only appends ``(topic, stamp, bytes)``
to a list; a thread of the part inserts the list every ``batch_interval`` (one ``executemany``,
sqlite's C code: little GIL) and commits every ``flush_interval``, so a process killed by
``kill -9`` loses at most that much, and :func:`write_metadata` makes what it committed
readable. At the end :func:`merge` writes the parts into one bag: one sqlite3 file, its messages
in time order (``INSERT ... SELECT`` per part, in the database engine), with a ``metadata.yaml``
that names every part and what each held (``rtht.parts``). One file, not a metadata file naming
the parts: rosbag2 reads the files of a bag one after another (they are splits in time), so
``ros2 bag play`` would play one part whole before the next, and Foxglove opens one file.
An MCAP bag is converted from the merged file at the end (rosbags' writer: seconds per 10^5
messages); the parts are sqlite3 in both cases, so a kill loses at most ``flush_interval`` of the
killed process's part whatever the final storage.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

from rtht_common.stamps import serialized_stamp_ns

MSG_NAMES = ('DisplacementDemand', 'ActuatorCommand', 'PhysicalFeedback', 'NumericalState',
             'PassivityDamping', 'Energy', 'TestStatus', 'Timing', 'LinkEvent')
#: The rosbag2 sqlite3 index of the messages by time: not in a part, made once in the merged bag.
TIMESTAMP_INDEX = 'timestamp_idx'
#: ``custom_data`` key of a part: the node (or process) that wrote it.
PART_KEY = 'rtht.part'
#: ``custom_data`` key of the merged bag: each part's name, what it held, and whether it was recovered (JSON).
PARTS_KEY = 'rtht.parts'


def _msg_dir() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('rtht_msgs')) / 'msg'


#: The one type of another package the rtht_msgs types hold (their ``header``), as Jazzy's std_msgs defines it.
HEADER_MSG = 'builtin_interfaces/Time stamp\nstring frame_id\n'


@lru_cache(maxsize=1)
def typestore() -> Any:
    """A typestore of the ``rtht_msgs`` types, registered from their .msg files, and what they hold
    (``std_msgs/msg/Header``, ``builtin_interfaces/msg/Time``): the same definitions, and so the same
    CDR bytes, message definitions and type hashes, as Jazzy's whole store (a test checks them), which
    costs each process that reads or writes a bag 0.4 s to build and is not needed."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)  # builtin_interfaces' Time and Duration
    types: dict[str, Any] = dict(get_types_from_msg(HEADER_MSG, 'std_msgs/msg/Header'))
    directory = _msg_dir()
    for name in MSG_NAMES:
        types.update(get_types_from_msg((directory / f'{name}.msg').read_text(), f'rtht_msgs/msg/{name}'))
    store.register(types)
    return store


def parts_directory(bag: Path) -> Path:
    """Where the parts of ``bag`` are written while the test runs: ``<bag>.parts`` (one folder a part)."""
    return Path(bag).with_name(f'{Path(bag).name}.parts')


def database_of(bag: Path) -> Path:
    """The sqlite3 file of a bag this module or the recorder wrote: ``<bag>/<bag name>.db3``."""
    return Path(bag) / f'{Path(bag).name}.db3'


class BagPart:
    """One process's part of the test's bag (see the module docstring).

    ``topics``: fully qualified topic -> message type (``/displacement_demand`` ->
    ``rtht_msgs/msg/DisplacementDemand``). :meth:`writer` gives the loop a function that records
    one serialized message of a topic (stamped with its header's time); :meth:`close` writes what is
    left and the part's ``metadata.yaml``. ``produced`` counts what was handed in, by topic.
    ``idle``: the inserting thread runs as background work (:func:`rtht_common.scheduler.make_background`:
    under ``SCHED_IDLE``, or ``SCHED_FIFO`` 1 in a process with a raised thread; beside a real-time loop,
    which leaves idle time every period). Not in lockstep, where the loop keeps every core busy and an
    idle thread could wait for the whole test, unsaved.
    """

    def __init__(self, path: Path, topics: Mapping[str, str], *, name: str, flush_interval: float = 1.0,
                 batch_interval: float = 0.05, idle: bool = False) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        self.name = name
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # rosbags writes the schema, the topics and their message definitions (the type hashes rosbag2 wants);
        # the messages this part inserts itself, from its own thread and connection.
        creator = Writer(self.path, version=9, storage_plugin=StoragePlugin.SQLITE3)
        creator.open()
        store = typestore()
        self._ids = {topic: creator.add_connection(topic, msgtype, typestore=store).id
                     for topic, msgtype in topics.items()}
        storage: Any = creator.storage
        # No timestamp index while the loop writes: it cost a third of each insert. The merged bag gets it
        # (merge), and a part read alone is read in time order all the same, only sorted at read.
        storage.conn.execute(f'DROP INDEX IF EXISTS {TIMESTAMP_INDEX}')
        storage.conn.commit()
        storage.conn.close()
        self.produced = {topic: 0 for topic in topics}
        self._pending: list[tuple[int, int, bytes]] = []
        self._stop = threading.Event()
        self._flush_interval = flush_interval
        self._batch_interval = batch_interval
        self._idle = idle
        self.error: BaseException | None = None
        self.closed = False
        self._thread = threading.Thread(target=self._run, name=f'bag part {name}', daemon=True)
        self._thread.start()

    def writer(self, topic: str) -> Callable[[bytes], None]:
        """A function that records one serialized message of ``topic`` (cheap: an append)."""
        topic_id = self._ids[topic]
        pending = self._pending
        produced = self.produced

        def write(raw: bytes) -> None:
            pending.append((topic_id, serialized_stamp_ns(raw), raw))
            produced[topic] += 1

        return write

    def _take(self) -> list[tuple[int, int, bytes]]:
        """What was appended so far (an append between the copy and the delete stays for the next take)."""
        batch = self._pending[:]
        del self._pending[:len(batch)]
        return batch

    def _run(self) -> None:
        if self._idle:
            from rtht_common.scheduler import make_background

            make_background()  # beside a real-time loop: the inserts never take the clock's core
        try:
            connection = sqlite3.connect(database_of(self.path))
            committed = time.monotonic()
            while True:
                stopping = self._stop.wait(self._batch_interval)
                batch = self._take()
                if batch:
                    connection.executemany('INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)',
                                           batch)
                now = time.monotonic()
                if stopping or now - committed >= self._flush_interval:
                    connection.commit()
                    committed = now
                if stopping and not self._pending:
                    break
            connection.close()
        except BaseException as error:  # noqa: BLE001 - told by close(), the part's process runs on
            self.error = error

    def close(self) -> None:
        """Write what is pending, commit, and write the part's ``metadata.yaml`` (idempotent)."""
        if self.closed:
            return
        self.closed = True
        self._stop.set()
        if self._idle and self._thread.native_id is not None:
            from rtht_common.scheduler import make_normal

            make_normal(threads=[self._thread.native_id])  # the loop has ended: what is left is written now
        self._thread.join()
        write_metadata(self.path, custom={PART_KEY: self.name,
                                          'rtht.produced': json.dumps(self.produced, sort_keys=True)})
        if self.error is not None:
            raise RuntimeError(f'bag part {self.path}: {self.error}') from self.error


def write_metadata(path: Path, *, custom: Mapping[str, str] | None = None) -> None:
    """Write ``metadata.yaml`` of the sqlite3 bag ``path`` from its database: topics, counts, times.

    What a bag part writes at close, what :func:`merge` writes for the merged bag, and what makes a
    killed process's part (or recorder's bag) readable up to its last commit."""
    import yaml

    path = Path(path)
    database = database_of(path)
    roll_back_to_last_commit(database)
    with sqlite3.connect(f'file:{database}?mode=ro', uri=True) as connection:
        topics = connection.execute('SELECT id, name, type, serialization_format, type_description_hash, '
                                    'offered_qos_profiles FROM topics ORDER BY id').fetchall()
        counts = dict(connection.execute('SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id').fetchall())
        first, last = connection.execute('SELECT MIN(timestamp), MAX(timestamp) FROM messages').fetchone()
    total = sum(counts.values())
    start, duration = (int(first), int(last) - int(first) + 1) if total else (0, 0)
    information = {
        'version': 9, 'storage_identifier': 'sqlite3', 'relative_file_paths': [database.name],
        'duration': {'nanoseconds': duration}, 'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total, 'compression_format': '', 'compression_mode': '', 'ros_distro': 'rosbags',
        'custom_data': dict(custom or {}),
        'files': [{'path': database.name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': total}],
        'topics_with_message_count': [
            {'message_count': int(counts.get(topic_id, 0)),
             'topic_metadata': {'name': name, 'type': msgtype, 'serialization_format': serialization,
                                'offered_qos_profiles': qos or [], 'type_description_hash': type_hash}}
            for topic_id, name, msgtype, serialization, type_hash, qos in topics],
    }
    (path / 'metadata.yaml').write_text(yaml.dump({'rosbag2_bagfile_information': information},
                                                  Dumper=getattr(yaml, 'CSafeDumper', yaml.SafeDumper)))


def load_metadata(text: str) -> Any:
    """The document of a ``metadata.yaml``'s ``text`` (``yaml.YAMLError`` as :func:`yaml.safe_load` raises it),
    with libyaml's safe loader where PyYAML has it: the pure-Python one took about 0.07 s a bag's metadata,
    and every run's summary reads it."""
    import yaml

    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))  # noqa: S506 - a safe loader


def custom_data(path: Path, document: Any = None) -> dict[str, str]:
    """The ``custom_data`` of a bag's ``metadata.yaml`` ({} when it has none); ``document``: the file's
    content, when the caller has read it already."""
    if document is None:
        document = load_metadata((Path(path) / 'metadata.yaml').read_text())
    return dict((document or {}).get('rosbag2_bagfile_information', {}).get('custom_data') or {})


def merge(parts: Sequence[Path], out: Path, *, storage: str = 'sqlite3',
          custom: Mapping[str, str] | None = None) -> dict[str, dict[str, Any]]:
    """Write the bags ``parts`` (sqlite3: the recorder's and each process's part) as one bag ``out``.

    A part without ``metadata.yaml`` (its process was killed) is taken up to its last commit and
    marked ``recovered``; one whose database cannot be read (killed before it wrote its tables) holds
    nothing and is marked so too; none readable at all is a ``ValueError``. Topics are matched by name
    (a topic in two parts is one topic of ``out``); ``custom``: the merged bag's ``custom_data`` (the
    recorder's), beside :data:`PARTS_KEY`. Returns, by part name, what each held (``counts``), whether it
    was ``recovered``, and what its process counted it made (``produced``, by topic; None for a recovered
    part, whose process could not say, and for the recorder's).
    """
    out = Path(out)
    if out.exists():
        raise FileExistsError(f'{out} exists already')
    target = out if storage == 'sqlite3' else out.with_name(f'{out.name}.sqlite3')
    target.mkdir(parents=True)
    held: dict[str, dict[str, Any]] = {}
    with sqlite3.connect(database_of(target)) as connection:
        first = True
        topic_ids: dict[str, int] = {}
        for part in parts:
            part = Path(part)
            if not database_of(part).is_file():
                continue
            recovered = not (part / 'metadata.yaml').is_file()
            own = custom_data(part) if not recovered else {}
            name = own.get(PART_KEY, part.name)
            # What the part's process says it made (a closed part: BagPart's count; None for the recorder's)
            produced = json.loads(own['rtht.produced']) if 'rtht.produced' in own else None
            if recovered:
                roll_back_to_last_commit(database_of(part))
            try:
                connection.execute('ATTACH DATABASE ? AS part', (f'file:{database_of(part)}?mode=ro',))
            except sqlite3.DatabaseError:  # not a database sqlite can open: nothing to take
                counts, recovered = {}, True
            else:
                try:
                    counts = _take_part(connection, topic_ids, schema=first)
                    first = False
                except sqlite3.DatabaseError:  # killed before its tables were written, or not a database
                    connection.rollback()
                    counts, recovered = {}, True
                connection.commit()
                connection.execute('DETACH DATABASE part')
            held[name] = {'counts': counts, 'recovered': recovered, 'produced': produced}
        if not first:
            connection.execute(f'CREATE INDEX IF NOT EXISTS {TIMESTAMP_INDEX} ON messages (timestamp ASC)')
    if first:
        raise ValueError(f'no part of {out} holds a readable bag database ({", ".join(str(p) for p in parts)})')
    merged_custom = {**(custom or {}), PARTS_KEY: json.dumps(held, sort_keys=True)}
    write_metadata(target, custom=merged_custom)
    if storage != 'sqlite3':
        _convert(target, out, storage=storage, custom=merged_custom)
        import shutil

        shutil.rmtree(target)
    return held


def roll_back_to_last_commit(database: Path) -> None:
    """Roll back the transaction a killed writer left open in ``database`` (its hot journal), so that
    the database reads as of its last commit.

    A part's process inserts between commits (every ``flush_interval``); once those inserts outgrow
    sqlite's page cache, sqlite writes pages into the database file itself, the originals kept in
    ``<database>-journal``. After ``kill -9`` that journal is hot: the file is not consistent until a
    connection that may write rolls it back, and a read-only one (as :func:`merge` attaches a part)
    fails with "attempt to write a readonly database". Any read on a read-write connection rolls it
    back; a file that is no database is left for the caller to find so.
    """
    database = Path(database)
    if not database.with_name(f'{database.name}-journal').exists():
        return
    connection = sqlite3.connect(database)
    try:
        connection.execute('SELECT COUNT(*) FROM sqlite_master').fetchone()
    except sqlite3.DatabaseError:
        pass
    finally:
        connection.close()


def _take_part(connection: sqlite3.Connection, topic_ids: dict[str, int], *, schema: bool) -> dict[str, int]:
    """Copy the attached database ``part`` into ``main``: its schema first if ``schema`` (message definitions
    included), its message definitions and topics (matched by name through ``topic_ids``) and its messages
    in order; the messages it held by topic."""
    if schema:
        for (sql,) in connection.execute("SELECT sql FROM part.sqlite_master WHERE type IN ('table', 'index') "
                                         "AND sql IS NOT NULL ORDER BY type DESC").fetchall():
            connection.execute(sql)
        connection.execute('INSERT INTO main.schema SELECT * FROM part.schema')
    known = {row[2] for row in connection.execute('SELECT * FROM main.message_definitions').fetchall()}
    for row in connection.execute('SELECT topic_type, encoding, encoded_message_definition, '
                                  'type_description_hash FROM part.message_definitions').fetchall():
        if row[0] not in known:
            connection.execute('INSERT INTO main.message_definitions (topic_type, encoding, '
                               'encoded_message_definition, type_description_hash) VALUES (?, ?, ?, ?)', row)
    counts = {}
    for topic_id, name, *rest in connection.execute(
            'SELECT id, name, type, serialization_format, offered_qos_profiles, type_description_hash '
            'FROM part.topics').fetchall():
        if name not in topic_ids:
            topic_ids[name] = len(topic_ids) + 1
            connection.execute('INSERT INTO main.topics VALUES (?, ?, ?, ?, ?, ?)', (topic_ids[name], name, *rest))
        cursor = connection.execute('INSERT INTO main.messages (topic_id, timestamp, data) SELECT ?, timestamp, data '
                                    'FROM part.messages WHERE topic_id = ? ORDER BY id', (topic_ids[name], topic_id))
        counts[name] = cursor.rowcount
    return counts


def _convert(source: Path, out: Path, *, storage: str, custom: Mapping[str, str]) -> None:
    """The sqlite3 bag ``source`` as a bag of ``storage`` (mcap) at ``out``, message for message."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    store = typestore()
    with Reader(source) as reader, Writer(out, version=9, storage_plugin=StoragePlugin[storage.upper()]) as writer:
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        connections = {connection.id: writer.add_connection(connection.topic, connection.msgtype, typestore=store)
                       for connection in reader.connections}
        for connection, timestamp, raw in reader.messages():
            writer.write(connections[connection.id], timestamp, raw)
