"""The launcher's check for a second graph in its namespace (pure: a node list in, names out)."""

from __future__ import annotations

from rtht_bringup.watch import duplicate_nodes

OURS = [('numerical', '/'), ('transfer', '/'), ('rig_sim', '/'), ('passivity', '/'), ('recorder', '/'),
        ('rtht_run_41', '/')]


def test_one_graph_has_no_duplicates() -> None:
    assert duplicate_nodes(OURS, ['/']) == []


def test_a_second_graph_in_the_namespace_is_named_node_by_node() -> None:
    other = [('numerical', '/'), ('rig_sim', '/'), ('rtht_run_42', '/')]
    assert duplicate_nodes(OURS + other, ['/']) == ['/numerical', '/rig_sim']


def test_namespaces_are_compared_exactly_and_a_trailing_slash_does_not_matter() -> None:
    """Two tests in /bench_a and /bench_b (or / and /bench_a) share node names, not a namespace."""
    elsewhere = [(name, '/bench_a') for name, _ in OURS]
    assert duplicate_nodes(OURS + elsewhere, ['/']) == []
    assert duplicate_nodes(elsewhere + elsewhere[:1], ['/bench_a/']) == ['/bench_a/numerical']
    assert duplicate_nodes(elsewhere + elsewhere[:1], ['/bench_b']) == []


def test_a_linked_test_checks_both_its_sites() -> None:
    site_b = [('rig_sim', '/site_b'), ('transfer', '/site_b')]
    assert duplicate_nodes(site_b + site_b[:1], ['/site_a', '/site_b']) == ['/site_b/rig_sim']


def test_only_the_graphs_own_node_names_count() -> None:
    """Two idle nodes that share a name no test graph uses (two leftover tools) are not another test."""
    tools = [('peer', '/'), ('peer', '/')]
    assert duplicate_nodes(OURS + tools, ['/']) == ['/peer']
    assert duplicate_nodes(OURS + tools, ['/'], names=('numerical', 'recorder')) == []
    assert duplicate_nodes(OURS + tools + [('recorder', '/')], ['/'], names=('numerical', 'recorder')) \
        == ['/recorder']
