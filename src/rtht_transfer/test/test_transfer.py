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


def test_the_limiter_clamps_to_the_stroke_and_speed_and_aborts_a_clamped_limit_cycle() -> None:
    import math

    from rtht_common.errors import TestAborted
    from rtht_transfer.limiter import CommandLimiter

    limiter = CommandLimiter(stroke=0.05, speed=4.7, rate=1000.0, max_clamped_steps=50)
    assert limiter.limit(0, 0.052) == pytest.approx(0.0047)  # from rest: one period of 4.7 m/s
    sent = [limiter.limit(step, 0.052) for step in range(1, 20)]
    assert max(sent) == 0.05 and limiter.clamped == 20
    # A 10 Hz oscillation of 60 mm that the stroke clamps for ~20 % of each cycle: within a second more
    # than 50 clamped commands -- an unstable test, not a quietly saturated one.
    limiter = CommandLimiter(stroke=0.05, speed=4.7, rate=1000.0, max_clamped_steps=50)
    with pytest.raises(TestAborted, match=r'actuator command clamped 51 times within 1 s at step \d+'):
        for step in range(1000):
            limiter.limit(step, 0.06 * math.sin(2 * math.pi * 10.0 * step / 1000.0))
