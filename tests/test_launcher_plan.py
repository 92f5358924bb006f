"""The launcher's plan of a run: the parameters each process reads (no ROS processes started)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from rtht_bringup.launcher import REACTING, TWO_SITE_SPIN, _plan, two_sites_in_real_time

REALTIME = {'timing.mode': 'realtime'}


def _planned(tmp_path: Path, config: dict[str, Any], *, composed: bool, link: bool) -> dict[str, dict[str, Any]]:
    """Each node's parameters in the params file the plan writes."""
    plan = _plan(config, tmp_path / 'run', namespace='/', composed=composed, link=link, site=None, view=False,
                 rig=None)
    document = yaml.safe_load(plan.params.read_text())
    return {key.removeprefix('/**/'): section['ros__parameters'] for key, section in document.items()}


def test_two_sites_composed_in_real_time_react_one_below_the_clock_and_the_clock_sleeps(tmp_path: Path) -> None:
    config = {node: dict(REALTIME) for node in ('numerical', *REACTING)}
    config['numerical']['timing.priority'] = 50
    planned = _planned(tmp_path, config, composed=True, link=True)
    assert {node: planned[node]['timing.priority'] for node in REACTING} == dict.fromkeys(REACTING, 49)
    assert planned['numerical']['timing.priority'] == 50
    assert planned['numerical']['timing.spin'] == TWO_SITE_SPIN == 0.0


def test_a_reacting_priority_and_a_clock_spin_the_user_set_are_kept() -> None:
    config = {'numerical': {**REALTIME, 'timing.priority': 50}, 'link': {**REALTIME, 'timing.priority': 0}}
    raised = two_sites_in_real_time(config)
    assert raised['link']['timing.priority'] == 0
    assert raised['transfer']['timing.priority'] == 49
    assert raised['numerical']['timing.spin'] == 0.0
    spun = {'numerical': {**REALTIME, 'timing.priority': 50, 'timing.spin': 0.0002}}
    assert two_sites_in_real_time(spun)['numerical']['timing.spin'] == 0.0002
    assert config['numerical'] == {**REALTIME, 'timing.priority': 50} and 'transfer' not in config  # not mutated


def test_nothing_is_raised_in_lockstep_at_the_normal_priority_or_without_both_sites_composed(tmp_path: Path) -> None:
    assert two_sites_in_real_time({'numerical': {'timing.priority': 50}}) == {'numerical': {'timing.priority': 50}}
    for clock in (0, 1):  # 1: nothing below it
        config = {'numerical': {**REALTIME, 'timing.priority': clock}}
        assert two_sites_in_real_time(config) == config
    config = {node: dict(REALTIME) for node in ('numerical', *REACTING)}
    config['numerical']['timing.priority'] = 50
    for index, (composed, link) in enumerate(((True, False), (False, True), (False, False))):
        planned = _planned(tmp_path / str(index), config, composed=composed, link=link)
        assert all('timing.priority' not in planned.get(node, {}) for node in REACTING), (composed, link)
        assert 'timing.spin' not in planned['numerical'], (composed, link)
