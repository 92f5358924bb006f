"""Params files and --set options resolve to validated per-node values."""

from __future__ import annotations

from pathlib import Path

import pytest

from rtht_analysis.graph import LOOP_NODES
from rtht_bringup.config import load_config, read_params_file, write_params_file
from rtht_common.errors import ConfigError


def test_params_file_nested_keys_and_wildcard(tmp_path: Path) -> None:
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    rate: 2000.0\n'
                    'rig_sim:\n  ros__parameters:\n    actuator:\n      model: delay\n      delay: 0.002\n')
    config = read_params_file(path, LOOP_NODES)
    assert config['rig_sim'] == {'rate': 2000.0, 'actuator.model': 'delay', 'actuator.delay': 0.002}
    assert config['numerical'] == {'rate': 2000.0} and config['passivity'] == {'rate': 2000.0}


def test_sets_override_the_file_and_are_coerced_to_the_declared_type(tmp_path: Path) -> None:
    """``passivity.b=25`` and ``*.rate=5000`` are integers as typed; the nodes get doubles."""
    path = tmp_path / 'p.yaml'
    write_params_file(path, {'passivity': {'b': 1.0}})
    config = load_config(path, ['passivity.b=25', 'rig_sim.actuator.model=tf2', '*.rate=5000'])
    assert config['passivity']['b'] == 25.0 and type(config['passivity']['b']) is float
    assert config['rig_sim']['actuator.model'] == 'tf2'
    assert {type(config[n]['rate']) for n in LOOP_NODES} == {float}
    assert {config[n]['rate'] for n in LOOP_NODES} == {5000.0}
    written = tmp_path / 'written.yaml'
    write_params_file(written, config)
    assert 'b: 25.0' in written.read_text()
    second = tmp_path / 'q.yaml'
    write_params_file(second, {'passivity': {'b': 3, 'enabled': False}})
    merged = load_config([path, second], [])
    assert merged['passivity'] == {'b': 3.0, 'enabled': False}


@pytest.mark.parametrize(('sets', 'message'), [
    (['passivity.b=-1'], r'^--set passivity.b=-1: passivity.b must be >= 0 N s/\(J m\), got -1.0$'),
    (['numerical.rate=10000'], 'must run at one rate'),
    (['rig.actuator.model=ideal'], "unknown node 'rig' \\(did you mean 'rig_sim'\\?\\)"),
    (['b=1'], 'NODE.PARAM=VALUE'),
    (['passivity.bb=1'], "passivity has no parameter 'bb' \\(did you mean 'b'\\?\\)"),
    (['recorder.storag=mcap'], "recorder has no parameter 'storag'"),
    (['*.rat=2000'], "no node has parameter 'rat'"),
    (['transfer.inverse_model.numerator=[1.0, x]'], "item 'x' is not a number"),
    (['numerical.start.required_nodes=[transfer, 3]'], 'item 3 is not a string'),
    (['passivity.enabled=maybe'], 'enabled must be a bool'),
])
def test_bad_sets_are_one_line_naming_the_option_key_and_reason(sets: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=message) as caught:
        load_config(None, sets)
    assert '\n' not in str(caught.value)


@pytest.mark.parametrize(('text', 'message'), [
    ('passivity:\n  ros__parameters: 5\n', 'passivity: ros__parameters must map parameter names to values, got 5'),
    ('passivity:\n  ros__parameters: [1, 2]\n', 'ros__parameters must map parameter names to values'),
    ('- 1\n- 2\n', 'a params file maps node names to ros__parameters, got list'),
    ('passivity:\n  b: 1.0\n', "section 'passivity' has no ros__parameters"),
    ('/**:\n  ros__parameters:\n    rat: 2000.0\n',
     "/\\*\\*: no node has parameter 'rat' \\(did you mean 'rate'\\?\\)"),
    ('recorder:\n  ros__parameters:\n    storag: mcap\n', "recorder has no parameter 'storag'"),
    ('transfer:\n  ros__parameters:\n    inverse_model:\n      numerator: [1.0, x]\n', "item 'x' is not a number"),
    ('numerical:\n  ros__parameters:\n    rate: fast\n', 'rate must be a number'),
    (':::\n  - [', r"bad.yaml: not valid YAML: line 2, column 6: expected the node content, but found "
                   r"'<stream end>' \(while parsing a flow node\)$"),
    ('passivity:\n  ros__parameters:\n    b: [1.0\n    c: 2\n',
     r"bad.yaml: not valid YAML: line 4, column 6: expected ',' or '\]', but got ':'"),
])
def test_bad_params_files_are_one_line_naming_the_file_key_and_reason(tmp_path: Path, text: str,
                                                                       message: str) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as caught:
        load_config(path, [])
    assert '\n' not in str(caught.value)
    assert str(path) in str(caught.value)


def test_the_link_is_checked_against_the_rate_only_when_the_test_runs_it() -> None:
    """At 200 Hz the default 3 ms retransmit delay is not a whole sample: that refuses ``--link``
    runs only; a test without the link node runs at any rate."""
    config = load_config(None, ['*.rate=200'])
    assert config['numerical']['rate'] == 200.0
    with pytest.raises(ConfigError, match=r'link: link.retransmit_delay 0.003 s is 0.6 samples at 200 Hz'):
        load_config(None, ['*.rate=200'], link=True)
    assert load_config(None, ['*.rate=200', 'link.retransmit_delay=0.005'], link=True)['link']['rate'] == 200.0


def test_a_missing_params_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=f'cannot read params file {tmp_path}/none.yaml: No such file'):
        load_config(tmp_path / 'none.yaml', [])


def test_the_parameter_reference_is_generated_from_the_declarations_and_current() -> None:
    from rtht_bringup.config import ALL_NODES
    from rtht_bringup.docs import parameter_reference

    page = (Path(__file__).resolve().parents[3] / 'docs' / 'parameters.md').read_text()
    assert page == parameter_reference(), 'regenerate it: python -m rtht_bringup.docs > docs/parameters.md'
    for node, specs in ALL_NODES.items():  # and it holds every parameter, with its run-time flag
        for spec in specs:
            assert f'| `{spec.name}` |' in page and f'## `{node}`' in page


def test_params_content_is_never_evaluated(tmp_path: Path) -> None:
    """A YAML tag that would run code in an unsafe loader is refused; nothing is executed."""
    marker = tmp_path / 'executed'
    path = tmp_path / 'evil.yaml'
    path.write_text("numerical:\n  ros__parameters:\n"
                    f"    duration: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ConfigError, match='evil.yaml'):
        load_config(path, [])
    with pytest.raises(ConfigError):
        load_config(None, [f"numerical.duration=!!python/object/apply:os.system ['touch {marker}']"])
    assert not marker.exists()


@pytest.mark.parametrize(('text', 'number'), [('1e3', 1000.0), ('1.4e6', 1.4e6), ('-2.5E-3', -2.5e-3),
                                              ('1_000', 1000.0)])
def test_numbers_as_people_write_them_in_sets_and_params_files(tmp_path: Path, text: str, number: float) -> None:
    """``1e3`` is a number wherever a float is declared (YAML 1.1 alone reads it as text), nested or dotted."""
    assert load_config(None, [f'numerical.excitation.amplitude={text}'])['numerical']['excitation.amplitude'] == number
    path = tmp_path / 'p.yaml'
    path.write_text(f'numerical:\n  ros__parameters:\n    excitation:\n      amplitude: {text}\n'
                    f'rig_sim:\n  ros__parameters:\n    specimen.stiffness: {text.lstrip("-")}\n')
    config = load_config(path, [])
    amplitude = config['numerical']['excitation.amplitude']
    assert amplitude == number and type(amplitude) is float
    assert config['rig_sim']['specimen.stiffness'] == abs(number)


def test_a_value_that_is_not_a_number_is_one_line_naming_the_file_line_and_value(tmp_path: Path) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text('passivity:\n  ros__parameters:\n    b: 1e3\n'
                    'rig_sim:\n  ros__parameters:\n    specimen:\n      stiffness: 1.4e6x\n')
    with pytest.raises(ConfigError) as caught:
        load_config(path, [])
    assert str(caught.value) == (f"{path}:7: rig_sim: rig_sim.specimen.stiffness must be a number, got '1.4e6x'")
    with pytest.raises(ConfigError, match=r"^--set passivity.b=1e3x: passivity.b must be a number, got '1e3x'$"):
        load_config(None, ['passivity.b=1e3x'])
