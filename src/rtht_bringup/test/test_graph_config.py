"""Params files and --set options resolve to validated per-node values."""

from __future__ import annotations

from pathlib import Path

import pytest

from rtht_bringup.cli import load_config
from rtht_bringup.graph import LOOP_NODES, read_params_file, write_params_file
from rtht_common.errors import ConfigError


def test_params_file_nested_keys_and_wildcard(tmp_path: Path) -> None:
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    rate: 2000.0\n'
                    'rig_sim:\n  ros__parameters:\n    actuator:\n      model: delay\n      delay: 0.002\n')
    config = read_params_file(path, LOOP_NODES)
    assert config['rig_sim'] == {'rate': 2000.0, 'actuator.model': 'delay', 'actuator.delay': 0.002}
    assert config['numerical'] == {'rate': 2000.0} and config['passivity'] == {'rate': 2000.0}


def test_sets_override_the_file_and_are_validated(tmp_path: Path) -> None:
    path = tmp_path / 'p.yaml'
    write_params_file(path, {'passivity': {'b': 1.0}})
    config = load_config(path, ['passivity.b=25', 'rig_sim.actuator.model=tf2', '*.rate=5000'])
    assert config['passivity']['b'] == 25 and config['rig_sim']['actuator.model'] == 'tf2'
    assert {config[n]['rate'] for n in LOOP_NODES} == {5000}
    second = tmp_path / 'q.yaml'
    write_params_file(second, {'passivity': {'b': 3.0, 'enabled': False}})
    merged = load_config([path, second], [])
    assert merged['passivity'] == {'b': 3.0, 'enabled': False}
    with pytest.raises(ConfigError, match='passivity: b must be >= 0'):
        load_config(None, ['passivity.b=-1'])
    with pytest.raises(ConfigError, match='must run at one rate'):
        load_config(None, ['numerical.rate=10000'])
    with pytest.raises(ConfigError, match="unknown node 'rig'"):
        load_config(None, ['rig.actuator.model=ideal'])
    with pytest.raises(ConfigError, match='NODE.PARAM=VALUE'):
        load_config(None, ['b=1'])


def test_readme_documents_every_parameter() -> None:
    from rtht_bringup.recorder_params import PARAMETERS as RECORDER

    readme = (Path(__file__).resolve().parents[3] / 'README.md').read_text()
    for node, specs in {**LOOP_NODES, 'recorder': RECORDER}.items():
        for spec in specs:
            assert f'`{spec.name}`' in readme, f'README lacks {node}.{spec.name}'
