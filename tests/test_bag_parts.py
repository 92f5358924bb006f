"""The test's bag in parts (``rtht_common.bagfile``): each process's part, one bag at the end, a killed part.

Round trips with the rosbags reader as the independent truth: what a part was handed is what the
merged bag holds, in time order, one file; a part whose process died mid-test is read up to its
last commit and named; the merged bag's metadata says what each part held.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from rtht_analysis.bag import read_test_bag, summarise_bag
from rtht_common import cdr
from rtht_common.bagfile import PARTS_KEY, BagPart, custom_data, merge
from rtht_common.topics import LOOP_TOPICS

EPOCH = 1_800_000_000_000_000_000
RATE = 1000.0


def _stamp(step: int) -> int:
    return EPOCH + step * 1_000_000


def _part(path: Path, name: str, topics: tuple[str, ...], **options: float) -> BagPart:
    return BagPart(path, {f'/{topic}': LOOP_TOPICS[topic] for topic in topics}, name=name, **options)


def _loop(directory: Path, steps: int) -> list[Path]:
    """Two parts written as two processes would: the numerical node's and the rig's."""
    numerical = _part(directory / 'numerical', 'numerical', ('displacement_demand',))
    rig = _part(directory / 'rig_sim', 'rig_sim', ('physical_feedback',))
    demand, feedback = numerical.writer('/displacement_demand'), rig.writer('/physical_feedback')
    for step in range(steps):
        demand(cdr.demand(_stamp(step), step, 1e-3 * step, 0.0))
        feedback(cdr.feedback(_stamp(step), step, 1e-3 * step, 2.0 * step, step))
    numerical.close()
    rig.close()
    assert numerical.produced == {'/displacement_demand': steps} and rig.produced == {'/physical_feedback': steps}
    return [directory / 'numerical', directory / 'rig_sim']


def test_our_typestore_defines_every_type_as_jazzys_whole_store_does() -> None:
    """``bagfile.typestore`` (the rtht_msgs types on rosbags' empty store, the Header written out) against
    Jazzy's whole store with the same .msg files registered: the same fields, message definitions and type
    hashes for every type a bag holds, so the bags are the same bytes and read the same anywhere."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from rtht_common.bagfile import MSG_NAMES, _msg_dir, typestore

    jazzy = get_typestore(Stores.ROS2_JAZZY)
    for name in MSG_NAMES:
        jazzy.register(get_types_from_msg((_msg_dir() / f'{name}.msg').read_text(), f'rtht_msgs/msg/{name}'))
    ours = typestore()
    for name in (*(f'rtht_msgs/msg/{n}' for n in MSG_NAMES), 'std_msgs/msg/Header', 'builtin_interfaces/msg/Time'):
        assert ours.fielddefs[name] == jazzy.fielddefs[name], name
        assert ours.generate_msgdef(name) == jazzy.generate_msgdef(name), name
        assert ours.hash_rihs01(name) == jazzy.hash_rihs01(name), name


def test_the_parts_are_one_bag_in_time_order_that_rosbags_reads(tmp_path: Path) -> None:
    parts = _loop(tmp_path / 'parts', 500)
    held = merge(parts, tmp_path / 'bag', custom={'rtht.namespace': '/'})
    # what each part holds, and what its process counted it made (its metadata)
    assert held == {'numerical': {'counts': {'/displacement_demand': 500}, 'recovered': False,
                                  'produced': {'/displacement_demand': 500}},
                    'rig_sim': {'counts': {'/physical_feedback': 500}, 'recovered': False,
                                'produced': {'/physical_feedback': 500}}}
    assert sorted(path.name for path in (tmp_path / 'bag').iterdir()) == ['bag.db3', 'metadata.yaml']
    with Reader(tmp_path / 'bag') as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {'/displacement_demand': 500,
                                                                    '/physical_feedback': 500}
        stamps = [timestamp for _, timestamp, _ in reader.messages()]
    assert stamps == sorted(stamps) and len(stamps) == 1000
    assert json.loads(custom_data(tmp_path / 'bag')[PARTS_KEY]) == held
    bag = read_test_bag(tmp_path / 'bag')
    assert bag.traces['displacement_demand']['step'].tolist() == list(range(500))
    assert bag.traces['physical_feedback']['f'].tolist() == [2.0 * step for step in range(500)]
    # a part is written without rosbag2's timestamp index (a third of each insert); the merged bag has it
    assert _indexes(parts[0]) == set() and _indexes(tmp_path / 'bag') == {'timestamp_idx'}
    with Reader(parts[0]) as reader:  # a part read alone is still in time order
        stamps = [timestamp for _, timestamp, _ in reader.messages()]
    assert stamps == sorted(stamps) and len(stamps) == 500


def _indexes(bag: Path) -> set[str]:
    import sqlite3

    from rtht_common.bagfile import database_of

    with sqlite3.connect(f'file:{database_of(bag)}?mode=ro', uri=True) as connection:
        return {name for (name,) in connection.execute(
            "SELECT name FROM sqlite_master WHERE type = 'index' AND sql IS NOT NULL").fetchall()}


def test_an_mcap_bag_is_converted_from_the_merged_parts(tmp_path: Path) -> None:
    parts = _loop(tmp_path / 'parts', 50)
    merge(parts, tmp_path / 'bag', storage='mcap')
    assert [path.suffix for path in (tmp_path / 'bag').iterdir() if path.name != 'metadata.yaml'] == ['.mcap']
    bag = read_test_bag(tmp_path / 'bag')
    assert bag.counts == {'displacement_demand': 50, 'physical_feedback': 50}
    assert not (tmp_path / 'bag.sqlite3').exists()


def test_a_killed_processs_part_is_read_up_to_its_last_commit_and_named(tmp_path: Path) -> None:
    """``kill -9`` mid-test: the part has no metadata.yaml; the merge takes what it committed (every
    ``flush_interval``) and marks it recovered; the summary names it and how many samples it lacks."""
    whole = _part(tmp_path / 'parts' / 'numerical', 'numerical', ('displacement_demand',))
    dying = _part(tmp_path / 'parts' / 'rig_sim', 'rig_sim', ('physical_feedback',), flush_interval=0.05,
                  batch_interval=0.01)
    demand, feedback = whole.writer('/displacement_demand'), dying.writer('/physical_feedback')
    for step in range(300):
        demand(cdr.demand(_stamp(step), step, 0.0, 0.0))
        if step < 200:
            feedback(cdr.feedback(_stamp(step), step, 0.0, 0.0, step))
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:  # until its thread committed what it was handed
        time.sleep(0.05)
        if dying._pending == []:  # noqa: SLF001 - the snapshot must follow a commit
            time.sleep(0.2)
            break
    snapshot = tmp_path / 'killed' / 'rig_sim'
    shutil.copytree(tmp_path / 'parts' / 'rig_sim', snapshot)  # the part as a kill -9 leaves it
    whole.close()
    dying.close()
    assert not (snapshot / 'metadata.yaml').exists()
    held = merge([tmp_path / 'parts' / 'numerical', snapshot], tmp_path / 'bag')
    assert held['rig_sim'] == {'counts': {'/physical_feedback': 200}, 'recovered': True, 'produced': None}
    summary = summarise_bag(read_test_bag(tmp_path / 'bag'))
    assert summary['short_parts'] == {'rig_sim': {'recovered': True, 'short_by': {'/physical_feedback': 100}}}
    assert summary['parts'] == {'numerical': {'/displacement_demand': 300}, 'rig_sim': {'/physical_feedback': 200}}
    assert summary['bag_complete'] is False


KILLED_MID_TRANSACTION = """
import os, signal, sys, time
from pathlib import Path
from rtht_common import cdr
from rtht_common.bagfile import BagPart
from rtht_common.topics import LOOP_TOPICS

part = BagPart(Path(sys.argv[1]), {'/physical_feedback': LOOP_TOPICS['physical_feedback']}, name='rig_sim',
               flush_interval=0.05, batch_interval=0.01)
feedback = part.writer('/physical_feedback')
def wait_written():
    while part._pending:
        time.sleep(0.01)
    time.sleep(0.2)
for step in range(200):
    feedback(cdr.feedback(1_800_000_000_000_000_000 + step, step, 0.0, 0.0, step))
wait_written()  # committed
part._flush_interval = 1e9  # then a transaction that outgrows sqlite's page cache, never committed
for step in range(200, 60_200):
    feedback(cdr.feedback(1_800_000_000_000_000_000 + step, step, 0.0, 0.0, step))
wait_written()
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_part_killed_mid_transaction_with_pages_in_its_file_is_rolled_back_to_its_last_commit(
        tmp_path: Path) -> None:
    """CI's kill -9 of a node in real time: the uncommitted inserts had spilled into the database file
    (a hot journal beside it), and the merge's read-only attach failed, so the aborted run had no bag."""
    import subprocess
    import sys

    dying = tmp_path / 'parts' / 'rig_sim'
    killed = subprocess.run([sys.executable, '-c', KILLED_MID_TRANSACTION, str(dying)], timeout=120.0,
                            check=False)
    assert killed.returncode == -9
    journals = list(dying.glob('*-journal'))
    assert journals and journals[0].stat().st_size > 0  # the hot journal a kill leaves
    whole = _part(tmp_path / 'parts' / 'numerical', 'numerical', ('displacement_demand',))
    demand = whole.writer('/displacement_demand')
    for step in range(300):
        demand(cdr.demand(_stamp(step), step, 0.0, 0.0))
    whole.close()
    held = merge([tmp_path / 'parts' / 'numerical', dying], tmp_path / 'bag')
    assert held['rig_sim'] == {'counts': {'/physical_feedback': 200}, 'recovered': True, 'produced': None}
    assert read_test_bag(tmp_path / 'bag').traces['physical_feedback']['step'].tolist() == list(range(200))


def test_a_merge_refuses_to_overwrite(tmp_path: Path) -> None:
    parts = _loop(tmp_path / 'parts', 5)
    (tmp_path / 'bag').mkdir()
    with pytest.raises(FileExistsError):
        merge(parts, tmp_path / 'bag')


def test_a_part_killed_before_it_wrote_its_tables_holds_nothing_and_the_rest_is_merged(tmp_path: Path) -> None:
    parts = _loop(tmp_path / 'parts', 20)
    empty = tmp_path / 'parts' / 'passivity'
    empty.mkdir()
    (empty / 'passivity.db3').write_bytes(b'')  # created, killed before its schema was written
    held = merge([*parts, empty], tmp_path / 'bag')
    assert held['passivity'] == {'counts': {}, 'recovered': True, 'produced': None}
    assert read_test_bag(tmp_path / 'bag').counts == {'displacement_demand': 20, 'physical_feedback': 20}


def test_a_run_whose_parts_cannot_be_merged_is_one_line_from_rtht_analyze(tmp_path: Path) -> None:
    import subprocess

    garbage = tmp_path / 'run' / 'bag.parts' / 'recorder'
    garbage.mkdir(parents=True)
    (garbage / 'recorder.db3').write_bytes(b'not a database at all' * 100)
    (tmp_path / 'run' / 'params.yaml').write_text('{}\n')
    done = subprocess.run(['rtht', 'analyze', str(tmp_path / 'run')], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.count('\n') == 1 and 'cannot be merged' in done.stderr and 'Traceback' not in done.stderr
    assert (garbage / 'recorder.db3').is_file()  # the parts are left as they were


def test_a_part_that_holds_less_than_its_process_made_is_short_whatever_the_steps() -> None:
    """In real time over a lossy link a node makes fewer samples than the steps (one for each input that reached
    it): judged against its own count, a whole part is not short, and one that lost any of what it made is,
    by that much."""
    from rtht_analysis.bag import short_parts

    whole = {'counts': {'/site_b/actuator_command': 950}, 'recovered': False,
             'produced': {'/site_b/actuator_command': 950}}
    lossy = {'counts': {'/site_b/actuator_command': 940}, 'recovered': False,
             'produced': {'/site_b/actuator_command': 950}}
    assert short_parts({'transfer': whole}, 1000, lockstep=False) == {}
    assert short_parts({'transfer': lossy}, 1000, lockstep=False) == {
        'transfer': {'recovered': False, 'short_by': {'/site_b/actuator_command': 10}}}
