"""The tolerant loop of the realtime behaviour tests is what ``loops.py`` says it is.

Checked against independent truths: the delay-independent limit against a brute-force
minimum over frequency, and the loop itself by the in-process reference run with a delay
far beyond any scheduling hiccup (stays bounded, slow, and the rig interlock never trips).
"""

from __future__ import annotations

import numpy as np
import pytest
from loops import NUMERICAL, RIG, delay_independent_limit, tolerant_loop

from rtht_analysis.reference import run_reference


@pytest.mark.parametrize(('mass', 'damping', 'stiffness'), [(1.0, 10.0, 4000.0), (1.0, 10.0, 1000.0),
                                                            (2.0, 90.0, 1000.0), (1.0, 200.0, 1000.0)])
def test_the_delay_independent_limit_is_the_minimum_modulus(mass: float, damping: float, stiffness: float) -> None:
    w = np.linspace(0.0, 10.0 * np.sqrt(stiffness / mass), 400_001)
    brute = np.min(np.abs(stiffness - mass * w**2 + 1j * damping * w))
    assert delay_independent_limit(mass, damping, stiffness) == pytest.approx(brute, rel=1e-6)


def test_the_tolerant_specimen_is_below_the_limit() -> None:
    limit = delay_independent_limit(NUMERICAL['mass'], NUMERICAL['damping'], NUMERICAL['stiffness'])
    assert RIG['specimen.stiffness'] < 0.85 * limit


@pytest.mark.parametrize('delay', [0.003, 0.05, 0.2])
def test_the_tolerant_loop_stays_bounded_and_slow_for_any_delay(delay: float) -> None:
    config = tolerant_loop(realtime=False, duration=10.0)
    config['rig_sim']['actuator.delay'] = delay
    config['passivity']['b'] = 0.0  # stable without the controller's help
    run = run_reference(config)
    assert run.outcome == 'finished', run.reason
    x = run.traces['physical_feedback']['x']
    assert 1e-3 < np.max(np.abs(x)) < 0.004  # it moves, and far inside the 0.1 m displacement limit
    # m/s: a gap of commands must last about 90 ms before the demand jumps 4.7 mm (the interlock's 4.7 m/s)
    assert np.max(np.abs(run.traces['numerical_state']['v'])) < 0.055
