"""The Foxglove layout of the live view, built with ``foxglove.layouts`` (the SDK's own layout model).

``python -m rtht_view.layout [NAMESPACE]`` prints it; the repository keeps the default-namespace one
in ``layouts/rtht_live.json`` (a test checks it is this module's output). In Foxglove: Layouts >
Import from file. Panels: x_N against x_P with the tracking error, Delta e, c_D (the damper
computed and the one applied), the timing figures, the test status as a coloured indicator, the
parameters (``passivity.b`` and the rest, editable) and an *operator abort* button.
"""

from __future__ import annotations

import json
import sys

import foxglove.layouts as fl


def layout(namespace: str = '') -> fl.Layout:
    """The live view's layout for a graph in ``namespace`` ('' or ``/rig1``)."""
    ns = namespace.rstrip('/')

    def series(path: str, label: str) -> fl.PlotSeries:
        return fl.PlotSeries(value=f'{ns}{path}', label=label, timestamp_method='receiveTime')

    def plot(title: str, paths: list[fl.PlotSeries], y_label: str) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=paths, show_legend=True, y_axis_label=y_label,
                                                              legend_display='top'))

    tracking = plot('Displacement: x_N demand, x_P measured (m)', [
        series('/displacement_demand.x', 'x_N'), series('/physical_feedback.x', 'x_P'),
        series('/view/tracking_error.error', 'x_N - x_P')], 'm')
    energy = plot('Energy added by the transfer system: delta_e = e_P - e_N (J)', [
        series('/view/delta_e.delta_e', 'delta_e'), series('/view/delta_e.e_physical', 'e_P'),
        series('/view/delta_e.e_numerical', 'e_N')], 'J')
    damper = plot('Passivity damper c_D = b delta_e (N s/m)', [
        series('/energy.damper_rate', 'c_D computed'), series('/numerical_state.damper_rate', 'c_D applied')], 'N s/m')
    clock = '/timing{node=="numerical"}'  # the clock's figures (every node publishes its own)
    timing = plot('Timing of the clock node (ms)', [
        series(f'{clock}.period_jitter_p99_ms', 'period jitter p99'),
        series(f'{clock}.loop_latency_p99_ms', 'loop latency p99'),
        series(f'{clock}.input_age_max_ms', 'input age max')], 'ms')
    status = fl.IndicatorPanel(title='Test status', config=fl.IndicatorConfig(
        path=f'{ns}/test_status.state', style='background', fallback_label='waiting', fallback_color='#808080',
        rules=[fl.IndicatorRule(raw_value='1', operator='=', color='#2e7d32', label='RUNNING'),
               fl.IndicatorRule(raw_value='4', operator='=', color='#1565c0', label='READY'),
               fl.IndicatorRule(raw_value='2', operator='=', color='#455a64', label='FINISHED'),
               fl.IndicatorRule(raw_value='3', operator='=', color='#c62828', label='ABORTED')]))
    reason = fl.RawMessagesPanel(title='Last test_status (reason)', config=fl.RawMessagesConfig(
        topic_path=f'{ns}/test_status'))
    abort = fl.ServiceCallPanel(title='Operator abort', config=fl.ServiceCallConfig(
        service_name=f'{ns}/view/abort', request_payload='{}', button_text='ABORT THE TEST', button_color='#c62828',
        button_tooltip='test_status ABORTED, reason "operator abort": every node stops, the rig holds safe'))
    left = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=tracking), fl.SplitItem(content=energy), fl.SplitItem(content=damper),
        fl.SplitItem(content=timing)])
    right = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(proportion=0.5, content=status), fl.SplitItem(proportion=0.6, content=abort),
        fl.SplitItem(proportion=1.5, content=fl.ParametersPanel(title='Parameters (<node>.<parameter>)')),
        fl.SplitItem(content=reason)])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=3, content=left), fl.SplitItem(proportion=1, content=right)]))


def layout_json(namespace: str = '') -> str:
    """The layout as the file Foxglove imports (indented, one trailing newline)."""
    return json.dumps(json.loads(layout(namespace).to_json()), indent=2) + '\n'


if __name__ == '__main__':
    sys.stdout.write(layout_json(sys.argv[1] if len(sys.argv) > 1 else ''))
