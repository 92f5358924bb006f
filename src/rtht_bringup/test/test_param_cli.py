"""``rtht param``'s values and names, and ``rtht``'s did-you-mean for a mistyped option (no rclpy)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from rtht_bringup.cli import build_parser, main, unknown_option
from rtht_bringup.param import did_you_mean, format_descriptor, format_value, node_path, value_for

DOUBLE, INTEGER, STRING, BOOL, DOUBLES = 3, 2, 4, 1, 8


@pytest.mark.parametrize(('text', 'value'), [('25', 25.0), ('25.0', 25.0), ('1e3', 1000.0), ('1_000', 1000.0),
                                             ('-2.5E-3', -2.5e-3)])
def test_a_number_for_a_double_is_sent_as_a_double(text: str, value: float) -> None:
    sent = value_for(DOUBLE, text)
    assert sent == value and type(sent) is float


def test_other_values_go_as_typed_for_the_node_to_judge() -> None:
    assert value_for(DOUBLE, 'abc') == 'abc'  # the node refuses it, with its own hint
    assert value_for(DOUBLES, '[1, 2e3]') == [1.0, 2000.0]
    assert value_for(INTEGER, '5') == 5 and value_for(INTEGER, '5.5') == 5.5
    assert value_for(STRING, 'delay') == 'delay' and value_for(STRING, '12') == '12'
    assert value_for(BOOL, 'true') is True


def test_names_as_ros2_param_takes_them_and_a_did_you_mean() -> None:
    assert node_path('passivity') == '/passivity' and node_path('/rig1/passivity') == '/rig1/passivity'
    nodes = ['/numerical', '/passivity', '/rig_sim', '/transfer']
    assert did_you_mean('/pasivity', nodes) == " (did you mean '/passivity'?)"
    assert did_you_mean('/rig1/rigsim', nodes) == " (did you mean '/rig_sim'?)"
    assert did_you_mean('bb', ['b', 'enabled']) == " (did you mean 'b'?)"
    assert did_you_mean('zzz', nodes) == ''


def test_values_and_descriptors_print_as_ros2_param_prints_them() -> None:
    assert format_value(DOUBLE, 25.0) == 'Double value is: 25.0'
    assert format_value(STRING, 'servo') == 'String value is: servo'
    assert format_value(0, None) == 'Parameter not set.'
    bounds = SimpleNamespace(from_value=0.0, to_value=1e4, step=0.0)
    descriptor = SimpleNamespace(name='b', type=DOUBLE, description='Passivity gain',
                                 additional_constraints='b >= 0 N s/(J m)', floating_point_range=[bounds],
                                 integer_range=[], read_only=True, dynamic_typing=False)
    assert format_descriptor(descriptor) == ('Parameter name: b\n  Type: double\n  Description: Passivity gain\n'
                                             '  Constraints:\n    Read only: true\n    Min value: 0.0\n'
                                             '    Max value: 10000.0\n    Additional constraints: b >= 0 N s/(J m)')


@pytest.mark.parametrize(('argv', 'message'), [
    (['run', '--parms', 'x.yaml', '--out', 'r'], 'unrecognized option --parms (did you mean --params?)'),
    (['analyze', 'runs/x', '--plot', 'p'], None),  # an abbreviation argparse takes (--plots)
    (['param', 'set', '--timeot', '3', 'a', 'b', 'c'], 'unrecognized option --timeot (did you mean --timeout?)'),
    (['margins', '--rnage', '1', '2'], 'unrecognized option --rnage (did you mean --range?)'),
    (['demo', '--zzz'], 'unrecognized option --zzz'),
    (['run', '--out', 'r', '--', '--parms'], None),
])
def test_a_mistyped_option_gets_a_did_you_mean(argv: list[str], message: str | None) -> None:
    found = unknown_option(build_parser(), argv)
    assert (found[1] if found else None) == message


def test_the_command_line_says_it_before_any_other_complaint(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(['run', '--parms', 'x.yaml'])  # --out is missing too: the typo is what to say
    assert caught.value.code == 2
    assert 'rtht run: error: unrecognized option --parms (did you mean --params?)' in capsys.readouterr().err


def test_a_negative_value_in_any_spelling_is_a_value_not_an_option() -> None:
    for value in ('-1e3', '-2.5E-3', '-1_000', '-1.5', '-.5'):
        args = build_parser().parse_args(['param', 'set', '/passivity', 'b', value])
        assert args.value == value
