"""A site's in-process edges: every reader gets the bytes, one input at a time, nested ones after."""

from __future__ import annotations

import threading

from rtht_common.local import LocalBus


def test_which_topics_stay_in_the_process_and_which_are_on_demand_on_dds() -> None:
    bus = LocalBus(('actuator_command', 'physical_feedback'), outside=('physical_feedback',))
    assert bus.carries('actuator_command') and bus.carries('physical_feedback')
    assert not bus.carries('displacement_demand')
    assert bus.on_demand('actuator_command')  # only the rig reads it, in this process
    assert not bus.on_demand('physical_feedback')  # the link reads it too: published always


def test_a_delivery_made_inside_an_input_runs_after_it_in_order_on_the_same_thread() -> None:
    """Site B: the demand's input publishes a command, whose input publishes a feedback that transfer reads.
    Each input runs whole before the next begins (no node is re-entered mid-step), in the order made."""
    bus = LocalBus(('actuator_command', 'physical_feedback'))
    events: list[str] = []

    def transfer_feedback(raw: bytes) -> None:
        events.append(f'transfer reads {raw.decode()}')

    def rig_command(raw: bytes) -> None:
        events.append(f'rig starts {raw.decode()}')
        bus.deliver('physical_feedback', b'feedback 7')
        events.append(f'rig ends {raw.decode()}')

    bus.read('actuator_command', rig_command)
    bus.read('physical_feedback', transfer_feedback)

    def transfer_demand(_: object) -> None:
        events.append('transfer starts demand 7')
        bus.deliver('actuator_command', b'command 7')
        events.append('transfer ends demand 7')

    bus.guarded(transfer_demand)(b'demand 7')
    assert events == ['transfer starts demand 7', 'transfer ends demand 7', 'rig starts command 7',
                      'rig ends command 7', 'transfer reads feedback 7']
    assert bus.readers('actuator_command') == 1 and bus.readers('displacement_demand') == 0
    bus.deliver('displacement_demand', b'nobody reads it here')  # no reader: nothing happens


def test_an_input_from_another_thread_waits_for_the_one_running() -> None:
    """The clock thread's delivery and the executor thread's DDS input never run a node's input at once."""
    bus = LocalBus(('numerical_state',))
    inside, release = threading.Event(), threading.Event()
    order: list[str] = []

    def slow_feedback(_: object) -> None:
        order.append('feedback starts')
        inside.set()
        release.wait(5.0)
        order.append('feedback ends')

    bus.read('numerical_state', lambda raw: order.append('state'))
    executor = threading.Thread(target=bus.guarded(slow_feedback), args=(b'feedback',))
    executor.start()
    assert inside.wait(5.0)
    clock = threading.Thread(target=bus.deliver, args=('numerical_state', b'state'))
    clock.start()
    clock.join(0.2)
    assert clock.is_alive() and order == ['feedback starts']  # waiting for the running input
    release.set()
    executor.join(5.0)
    clock.join(5.0)
    assert order == ['feedback starts', 'feedback ends', 'state']
