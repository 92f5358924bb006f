"""The parameters the view offers: names, routing, the value sent for what the protocol carries."""

from __future__ import annotations

import pytest

from rtht_view.steering import ParameterTable, Refused, RemoteParameter, coerce

B = RemoteParameter(node='/passivity', label='passivity', name='b', kind='double', value=1.0)
ORDER = RemoteParameter(node='/rig1/transfer', label='transfer', name='polynomial.order', kind='integer', value=2)


def test_a_whole_number_is_a_float_for_a_double_and_nothing_else_is_converted() -> None:
    assert coerce(B, 25) == 25.0 and isinstance(coerce(B, 25), float)
    assert coerce(B, 'abc') == 'abc' and coerce(B, True) is True  # the node refuses these with its reason
    assert coerce(ORDER, 3) == 3 and coerce(ORDER, 3.5) == 3.5
    array = RemoteParameter(node='/t', label='t', name='n', kind='double array', value=[1.0])
    assert coerce(array, [1, 2]) == [1.0, 2.0] and coerce(array, [1, 'a']) == [1, 'a']


def test_the_table_names_parameters_by_node_and_routes_a_set() -> None:
    table = ParameterTable()
    table.add(B)
    table.add(ORDER)
    assert [p.full_name for p in table.get([])] == ['passivity.b', 'transfer.polynomial.order']
    assert table.get(['transfer.polynomial.order', 'nope']) == [ORDER]
    assert table.route('passivity.b') is B
    with pytest.raises(Refused, match=r"passivity\.bb: the view offers no such run-time parameter \(did you mean "
                                      r"'passivity\.b'\?\)"):
        table.route('passivity.bb')
    assert table.update('/passivity', 'b', 25.0).value == 25.0
    assert table.get(['passivity.b'])[0].value == 25.0
    assert table.update('/passivity', 'enabled', False) is None
