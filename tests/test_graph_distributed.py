"""Integration: a distributed test, the sites coupled by the link emulator, on one host and on two.

One host: ``rtht run --link`` puts site A (numerical, passivity, recorder, link) and site B
(transfer, rig_sim) in namespaces of their own. Two hosts: ``--sites`` runs each site in a
network namespace of its own, discovering the other over veth (marker ``distributed``:
needs root, skips with the reason elsewhere). In lockstep both equal the reference loop
with the same link sample for sample; in realtime the timing block reports the link.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from loops import LENIENT, REALTIME_RATE, tolerant_loop

from rtht_analysis.bag import read_test_bag
from rtht_analysis.reference import run_reference
from rtht_bringup.launcher import run_test
from rtht_bringup.netns import unavailable
from rtht_common.params import resolve
from rtht_common.topics import DISPLACEMENT_DEMAND, FIELDS, PHYSICAL_FEEDBACK
from rtht_link.channel import DROPPED
from rtht_link.config import PARAMETERS as LINK_PARAMETERS
from rtht_link.config import build_channels

pytestmark = pytest.mark.graph

SINE = {'excitation.type': 'sine', 'excitation.amplitude': 8.0, 'excitation.frequency': 5.0, 'duration': 1.5}
SERVO_CUBIC = {'actuator.model': 'servo', 'specimen.model': 'cubic'}
NO_NETNS = unavailable()



def _config(b: float, **link: Any) -> dict[str, dict[str, Any]]:
    return {'numerical': dict(SINE), 'rig_sim': dict(SERVO_CUBIC), 'passivity': {'b': b},
            'link': {'delay': 0.002, **link}}


def _assert_equals_reference(bag_path: Path, config: dict[str, dict[str, Any]]) -> None:
    """Site A's view and site B's own traces both equal the linked reference loop, sample for sample."""
    reference = run_reference(config, link=True)
    bag = read_test_bag(bag_path)
    for topic, columns in FIELDS.items():
        expected = reference.traces[topic]
        assert bag.traces[topic]['step'].tolist() == list(range(expected[columns[0]].size)), topic
        for name in columns:
            assert np.array_equal(bag.traces[topic][name], expected[name]), f'site A {topic}.{name}'
    far = bag.far['/site_b']
    for topic in (DISPLACEMENT_DEMAND, PHYSICAL_FEEDBACK):
        for name in FIELDS[topic]:
            assert np.array_equal(far[topic][name], reference.far_traces[topic][name]), f'site B {topic}.{name}'
    assert bag.final_status() is not None
    assert reference.outcome == ('finished' if bag.final_status()['state'] == 2 else 'aborted')


@pytest.mark.parametrize('composed', [False, True], ids=['a-process-a-node', 'a-process-a-site'])
def test_one_host_link_lockstep_equals_the_linked_reference_and_records_both_sides(tmp_path: Path,
                                                                                   composed: bool) -> None:
    """A process a node, or (``--composed``) a process a site: numerical and passivity in one, transfer and
    rig_sim in the other, their edges inside the process; the same numbers either way."""
    config = _config(25.0)
    result = run_test(config, tmp_path / 'run', progress=None, link=True, composed=composed)
    assert set(result.logs) == ({'recorder', 'link', 'site_a', 'site_b'} if composed else
                                {'recorder', 'link', 'numerical', 'passivity', 'transfer', 'rig_sim'})
    summary = result.summary
    assert summary['outcome'] == 'finished' and summary['steps'] == 1500
    _assert_equals_reference(result.bag, config)
    bag = read_test_bag(result.bag)
    # What each side saw: site B receives demand j - 2 at step j, site A feedback j - 2.
    demand_a, demand_b = bag.traces[DISPLACEMENT_DEMAND]['x'], bag.far['/site_b'][DISPLACEMENT_DEMAND]['x']
    assert np.array_equal(demand_b[2:], demand_a[:-2]) and not demand_b[:2].any()
    feedback_b, feedback_a = bag.far['/site_b'][PHYSICAL_FEEDBACK]['x'], bag.traces[PHYSICAL_FEEDBACK]['x']
    assert np.array_equal(feedback_a[2:], feedback_b[:-2])
    # What the link did to each sample, and the counts.
    for topic in (DISPLACEMENT_DEMAND, PHYSICAL_FEEDBACK):
        figures = summary['link'][topic]
        assert (figures['samples'], figures['dropped'], figures['retransmitted']) == (1500, 0, 0)
        assert figures['delay_mean_s'] == pytest.approx(0.002) and figures['delay_max_s'] == pytest.approx(0.002)
    assert summary['counts']['/site_b/actuator_command'] == 1500
    assert summary['timing']['link_delay_p50_ms'] == pytest.approx(2.0, abs=0.01)


def test_one_host_link_b0_diverges_where_the_same_loop_without_link_is_stable(tmp_path: Path) -> None:
    config = _config(0.0)
    config['numerical']['duration'] = 3.0
    result = run_test(config, tmp_path / 'run', progress=None, link=True)
    assert result.summary['outcome'] == 'aborted'
    assert result.summary['reason'].startswith('rig_sim: displacement limit 0.05 m exceeded')
    _assert_equals_reference(result.bag, config)
    # rtht analyze gives the boundary of the loop the run had (the link's delay included) first, and the
    # specimen above it -- as the run itself found by diverging.
    from rtht_analysis.analyze import analyse, format_summary
    from rtht_analysis.margins import margins_table
    from rtht_bringup.config import run_values

    analysis, _ = analyse(result.bag, run_values(result.bag))
    stability = analysis['stability']
    linked = margins_table(config, low=1000.0, high=2000.0, points=2, link=True).critical
    alone = margins_table(config, low=1000.0, high=2000.0, points=2).critical
    assert stability['link'] and stability['critical_stiffness_N_per_m'] == linked != alone
    assert stability['specimen_above_boundary'] and stability['specimen_stiffness_N_per_m'] > linked
    line = format_summary(analysis).splitlines()[2]
    assert line.startswith("  stability of this run's loop (b = 0): ") and '+4 ms latency' in line
    assert f'unstable above k_P = {linked / 1e3:.3f} N/mm' in line and line.endswith(
        'is above it: this loop without passivity control is unstable with it')


@pytest.mark.parametrize('composed', [False, True], ids=['a-process-a-node', 'a-process-a-site'])
def test_a_lossy_jittery_link_in_lockstep_is_deterministic_and_counted(tmp_path: Path, composed: bool) -> None:
    config = _config(25.0, loss=0.05, jitter=0.001, seed=3)
    result = run_test(config, tmp_path / 'run', progress=None, link=True, composed=composed)
    assert result.summary['outcome'] == 'finished'
    _assert_equals_reference(result.bag, config)
    # The drops recorded are the channels' own draws for this seed (an independent replay).
    values = resolve(LINK_PARAMETERS, config['link'])
    for topic, channel in build_channels(values).items():
        fates = [channel.send(float(step)).fate for step in range(1500)]
        assert result.summary['link'][topic]['dropped'] == fates.count(DROPPED) > 0


def test_sites_as_processes_in_real_time_over_a_lossy_link_keep_every_sample_each_process_made(tmp_path: Path) -> None:
    """Real time, a process a site, 5 % of the samples lost each way: site B makes a command and a feedback for
    each demand that reached it (fewer than the steps), and the bag holds every sample each process made
    (each part's count of its topics equals what its process counted it made, the link's link_events too) --
    the loss is the link's, not the record's. The timing block has each node's report."""
    config = tolerant_loop(duration=3.0)
    config['link'] = {**LENIENT, 'rate': REALTIME_RATE, 'delay': 0.001, 'loss': 0.05, 'seed': 2}
    config['passivity']['b'] = 25.0
    result = run_test(config, tmp_path / 'run', progress=None, link=True, composed=True)
    summary = result.summary
    assert summary['outcome'] == 'finished', summary['reason']
    assert summary['short_parts'] == {} and summary['bag_complete']
    steps = summary['steps']
    for name in ('numerical', 'passivity', 'transfer', 'rig_sim', 'link'):  # the link: its link_events
        made = summary['produced'][name]
        assert made and summary['parts'][name] == made, name
        for topic, count in made.items():  # the bag's count (site A's topics as the recorder there names them)
            assert summary['counts'][topic.removeprefix('/site_a/')] == count, topic
    demand = summary['produced']['numerical']['/site_a/displacement_demand']
    commands = summary['produced']['transfer']['/site_b/actuator_command']
    # The numerical node made every step's demand. The bag's steps (its energy samples) can be one fewer: in real
    # time the test may end before the last step's feedback is back over the link (seen once in a fresh clone).
    assert demand == summary['total_steps'] and steps in (demand - 1, demand), (demand, steps)
    assert commands < demand - 0.02 * demand  # what the link lost never reached site B
    assert set(summary['timing']['nodes']) == {'numerical', 'transfer', 'rig_sim', 'passivity', 'link'}
    assert summary['link'][DISPLACEMENT_DEMAND]['dropped'] > 0
    # what the parts hold crossed no DDS for the record: the recorder's own part has the status and timing only
    assert set(summary['parts']['recorder']) <= {'/site_a/test_status', '/site_a/timing'}, summary['parts']


@pytest.mark.distributed
@pytest.mark.skipif(NO_NETNS is not None, reason=f'network namespaces: {NO_NETNS}')
@pytest.mark.parametrize('link', [False, True], ids=['same-namespace', 'link'])
def test_two_hosts_lockstep_equals_one_host_sample_for_sample(tmp_path: Path, link: bool) -> None:
    config = _config(25.0)
    result = run_test(config, tmp_path / 'run', progress=None, link=link, sites=True)
    assert result.summary['outcome'] == 'finished', result.summary['reason']
    if link:
        _assert_equals_reference(result.bag, config)
    else:
        reference = run_reference(config)
        bag = read_test_bag(result.bag)
        for topic, columns in FIELDS.items():
            for name in columns:
                assert np.array_equal(bag.traces[topic][name], reference.traces[topic][name]), f'{topic}.{name}'


@pytest.mark.distributed
@pytest.mark.skipif(NO_NETNS is not None, reason=f'network namespaces: {NO_NETNS}')
def test_two_hosts_realtime_reports_the_link_latency(tmp_path: Path) -> None:
    """Realtime across the namespaces: the link's one-way delay and the round trip are measured.

    Only bounds that hold by construction are asserted (a sample is never published before
    its delay; the round trip crosses the link twice); how well they hold is benchmarked.
    """
    # The tolerant loop (loops.py): on 2 loaded cores the realtime round trip can reach tens of ms (the
    # README's outcome table), and this test is about what the timing block reports, not about stability.
    config = tolerant_loop(duration=4.0)
    config['link'] = {**LENIENT, 'rate': REALTIME_RATE}
    config['passivity']['b'] = 25.0
    config['link'].update(delay=0.002, jitter=0.0005, seed=1)
    result = run_test(config, tmp_path / 'run', progress=None, link=True, sites=True)
    summary = result.summary
    assert summary['outcome'] == 'finished', summary['reason']
    timing = summary['timing']
    assert timing['mode'] == 'realtime'
    assert 'link_delay_p50_ms' in timing, f"no timing report of the link in the bag: {sorted(timing['nodes'])}"
    assert timing['link_delay_p50_ms'] >= 1.5 and timing['link_delay_max_ms'] >= timing['link_delay_p50_ms']
    assert timing['loop_latency_p50_ms'] >= 2 * 1.5
    assert set(timing['nodes']) == {'numerical', 'transfer', 'rig_sim', 'passivity', 'link'}
    assert summary['link'][DISPLACEMENT_DEMAND]['samples'] > 0.25 * 4.0 * REALTIME_RATE
