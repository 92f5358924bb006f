"""The composed loop's DOF frame: packed on the clock thread, attached by the publisher to its tick's sample."""

from __future__ import annotations

from rtht_bringup.loop_publisher import _frames
from rtht_common.messages import pack_dofs, unpack_dofs
from rtht_numerical.substructure import NumericalSample


def test_a_dof_frame_round_trips_and_waits_for_its_bytes() -> None:
    sample = NumericalSample(step=3, x=0.1, v=0.2, excitation=0.0, interface_force=0.0, damper_force=0.0,
                             dof_x=(0.1, 0.25, -0.5), dof_v=(0.2, 1e-9, -3.0))
    frame = pack_dofs(sample)
    assert unpack_dofs(frame) == (sample.dof_x, sample.dof_v, len(frame))
    assert unpack_dofs(frame[:-1]) is None and unpack_dofs(frame[:2]) is None
    assert pack_dofs(NumericalSample(step=0, x=0.0, v=0.0, excitation=0.0, interface_force=0.0,
                                     damper_force=0.0)) == b''


def test_the_publisher_takes_a_dof_frame_only_once_it_is_whole() -> None:
    class Publisher:
        def __init__(self) -> None:
            self.got: list[tuple] = []

        def dofs(self, dof_x: tuple, dof_v: tuple) -> None:
            self.got.append((dof_x, dof_v))

    sample = NumericalSample(step=1, x=0.0, v=0.0, excitation=0.0, interface_force=0.0, damper_force=0.0,
                             dof_x=(1.0, 2.0), dof_v=(3.0, 4.0))
    data = b'D' + pack_dofs(sample)
    publisher = Publisher()
    assert _frames(memoryview(data[:-3]), publisher) == 0 and publisher.got == []  # type: ignore[arg-type]
    assert _frames(memoryview(data), publisher) == len(data)  # type: ignore[arg-type]
    assert publisher.got == [((1.0, 2.0), (3.0, 4.0))]
