"""Transfer system core: pass-through; a non-finite sample never reaches the actuator."""

from __future__ import annotations

import math

import pytest

from rtht_common.errors import NonFiniteError
from rtht_transfer.compensator import Command, TransferSystem


def test_pass_through_commands_the_demand() -> None:
    transfer = TransferSystem(rate=1000.0)
    assert transfer.step(step=0, x_demand=0.004, v_demand=0.1) == Command(x=0.004, force_feedforward=0.0)


@pytest.mark.parametrize('x, v', [(math.nan, 0.0), (0.0, math.inf)])
def test_non_finite_demand_is_refused(x: float, v: float) -> None:
    with pytest.raises(NonFiniteError, match='non-finite displacement demand at step 7'):
        TransferSystem(rate=1000.0).step(step=7, x_demand=x, v_demand=v)


def test_a_broken_compensator_cannot_emit_nan() -> None:
    class Broken:
        def step(self, **_: object) -> float:
            return math.nan

        def record_command(self, command: float) -> None:
            pass

    with pytest.raises(NonFiniteError, match='compensator broken produced a non-finite command'):
        TransferSystem(rate=1000.0, compensators={'broken': Broken()}, selected='broken').step(
            step=0, x_demand=0.0, v_demand=0.0)
