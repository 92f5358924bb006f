"""Loops for the realtime *behaviour* tests: ones that no scheduling hiccup can make unstable.

On 2 loaded cores the realtime round trip reaches tens of ms, and under heavy load hundreds
(measured: p50 162 ms with two CPU hogs). The behaviour tests (a timing block is reported, a
kill ends the test, a stall is detected) must not end early because the *physics* diverged
or the rig interlock tripped on a late-sample jump, so they run a loop chosen for it:

- Delay-independent stability: the characteristic equation m s^2 + c s + k_N + k_P e^{-s tau}
  has no root crossing the imaginary axis for any delay tau when k_P < min over w of
  |k_N - m w^2 + j c w| (about c sqrt(k_N / m) for light damping). With m = 1 kg,
  c = 10 N s/m, k_N = 4000 N/m that minimum is 630 N/m; the specimen is 500 N/m.
- Small velocities: the 10 N, 2 Hz sine moves the mass about 2.3 mm at under 0.053 m/s
  (start transient included, any delay), so a run of late commands (the rig then sees the
  demand jump) needs a gap of about 90 ms before the jump looks faster than the 4.7 m/s
  velocity interlock.

- A 200 Hz loop in realtime: the graph is six Python processes on 2 cores, and at 1 kHz one
  busy core elsewhere starves it (measured with one CPU hog: loop latency p50 234 ms, 4.4 s of
  wall time for a 3 s test). The behaviours tested do not depend on the rate, and at 200 Hz a
  50 ms hiccup is 10 periods, not 50.

How *well* the timing holds at 1 kHz is measured in ``bench/realtime.py``, never asserted in tests.
"""

from __future__ import annotations

import math
from typing import Any

#: Overruns and input age are measured, not the point of a behaviour test.
LENIENT: dict[str, Any] = {'timing.mode': 'realtime', 'timing.max_overrun_fraction': 1.0,
                           'timing.max_input_age': 3.0}
NUMERICAL: dict[str, Any] = {'mass': 1.0, 'damping': 10.0, 'stiffness': 4000.0, 'excitation.type': 'sine',
                             'excitation.amplitude': 10.0, 'excitation.frequency': 2.0}
RIG: dict[str, Any] = {'actuator.model': 'delay', 'specimen.model': 'linear', 'specimen.stiffness': 500.0}
NODES = ('numerical', 'transfer', 'rig_sim', 'passivity')
#: Loop rate of the realtime behaviour tests (Hz); lockstep keeps the node default, 1 kHz.
REALTIME_RATE = 200.0


def delay_independent_limit(mass: float, damping: float, stiffness: float) -> float:
    """min over w of |k - m w^2 + j c w| (N/m): below it a spring specimen is stable for every delay."""
    if damping**2 >= 2.0 * mass * stiffness:  # the minimum is at w = 0
        return stiffness
    w2 = stiffness / mass - damping**2 / (2.0 * mass**2)
    return math.hypot(stiffness - mass * w2, damping * math.sqrt(w2))


def tolerant_loop(*, realtime: bool = True, **numerical: Any) -> dict[str, dict[str, Any]]:
    """Per-node parameters of the tolerant loop; ``numerical`` overrides (duration, ...).

    ``realtime``: the lenient realtime timing at :data:`REALTIME_RATE` on every node.
    """
    timing = {**LENIENT, 'rate': REALTIME_RATE} if realtime else {}
    config: dict[str, dict[str, Any]] = {node: dict(timing) for node in NODES}
    config['numerical'].update(NUMERICAL, **numerical)
    config['rig_sim'].update(RIG)
    return config


def assert_traces_equal(bag: Any, reference: Any) -> None:
    """Every loop field of every topic, and every DOF of a linear model, equal between a bag and the
    in-process reference loop (``np.array_equal``: sample for sample, bit for bit)."""
    import numpy as np

    from rtht_common.topics import FIELDS

    for topic, columns in FIELDS.items():
        for name in columns:
            assert np.array_equal(bag.traces[topic][name], reference.traces[topic][name]), f'{topic}.{name}'
    for name in ('x', 'v'):
        if reference.dofs:
            np.testing.assert_array_equal(bag.dofs[name], reference.dofs[name])
