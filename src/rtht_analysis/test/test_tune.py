"""``rtht tune``'s search: a synthetic cost with a known minimum, the stability boundary against a
bisection of reference runs, the figures of one run, and the inputs it refuses."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from rtht_analysis import tune
from rtht_analysis.reference import run_reference
from rtht_common.errors import ConfigError


def synthetic(boundary: float = 0.0, corner_scale: Sequence[float] = (1.0,)) -> tune.Evaluator:
    """Terms of a known cost: S = 1/b, D = b/100 (times a corner's factor), unstable below ``boundary``.

    ``w_s / b + w_d b / 100`` is least at ``b* = 10 sqrt(w_s / w_d)``; the worst corner is the largest factor.
    """
    def evaluate(wanted: Sequence[tuple[float, int]]) -> list[tune.Terms]:
        out = []
        for gain, corner in wanted:
            scale = corner_scale[corner]
            out.append(tune.Terms(stable=gain >= boundary, reason='' if gain >= boundary else 'synthetic',
                                  max_delta_e=1.0 / gain, stability=scale / gain, nrms=scale * gain / 100.0,
                                  thd_added=0.0, distortion=scale * gain / 100.0))
        return out
    return evaluate


@pytest.mark.parametrize('weights', [(1.0, 1.0), (10.0, 1.0), (1.0, 10.0)])
def test_the_search_finds_the_known_minimum_of_a_synthetic_cost(weights: tuple[float, float]) -> None:
    w_s, w_d = weights
    gain, candidates, smallest, _, runs = tune.search(synthetic(corner_scale=(1.0, 1.2, 0.9)), corners=3,
                                                      weights=tune.Weights(w_s, w_d), low=0.1, high=1e4)
    optimum = 10.0 * math.sqrt(w_s / w_d)
    assert gain == pytest.approx(optimum, rel=0.05)
    best_cost = 1.2 * (w_s / optimum + w_d * optimum / 100.0)  # the worst corner's
    chosen = next(c for c in candidates if c.gain == gain)
    assert chosen.cost(tune.Weights(w_s, w_d)) == pytest.approx(best_cost, rel=1e-3)
    assert len(chosen.terms) == 3 and smallest == 0.1
    assert runs < 60


def test_the_search_refuses_the_unstable_gains_and_bisects_their_boundary() -> None:
    gain, _, smallest, bracket, _ = tune.search(synthetic(boundary=37.0), corners=1, weights=tune.Weights(1, 1),
                                                low=0.1, high=1e4)
    assert gain == pytest.approx(37.0, rel=0.03)  # the unconstrained optimum, 10, is unstable
    assert smallest is not None and bracket is not None
    assert bracket[0] < 37.0 <= bracket[1] == smallest and smallest / bracket[0] <= tune.BOUNDARY_TOLERANCE
    none = tune.search(synthetic(boundary=1e5), corners=1, weights=tune.Weights(1, 1), low=0.1, high=1e4)
    assert none[0] is None and none[2] is None


DELAY_LINEAR = {'numerical': {'excitation.type': 'step', 'excitation.amplitude': 10.0, 'duration': 2.0},
                'rig_sim': {'actuator.model': 'delay', 'actuator.delay': 0.003, 'specimen.model': 'linear',
                            'specimen.stiffness': 20000.0}}


def test_the_smallest_stable_gain_agrees_with_a_bisection_of_reference_runs() -> None:
    """Delay actuator, linear specimen above its boundary (unstable at b = 0): tune's smallest stable b
    against a plain bisection of the run's outcome, written here."""
    def finishes(gain: float) -> bool:
        return run_reference({**DELAY_LINEAR, 'passivity': {'b': gain}}).outcome == 'finished'

    assert not finishes(0.0)
    low, high = 0.1, 1e4
    assert not finishes(low) and finishes(high)
    while high / low > 1.01:
        middle = math.sqrt(low * high)
        low, high = (low, middle) if finishes(middle) else (middle, high)
    tuning = tune.tune(DELAY_LINEAR, weights=tune.Weights(1, 1), groups=())
    assert tuning.smallest_stable is not None and tuning.boundary is not None
    assert tuning.boundary[0] < high * 1.01 and tuning.smallest_stable > low / 1.01
    assert tuning.smallest_stable == pytest.approx(high, rel=0.03)


def test_one_runs_figures_against_the_emulated_system() -> None:
    """An ideal actuator tracks the emulated system (within the sampled integration: under 1 %), adding no
    energy; a 10 ms delay does neither."""
    sine = {'numerical': {'excitation.type': 'sine', 'excitation.frequency': 2.0, 'excitation.amplitude': 20.0,
                          'duration': 4.0},
            'rig_sim': {'actuator.model': 'ideal'}, 'passivity': {'b': 1.0}}
    ideal = tune.measure(sine)
    assert ideal.stable and ideal.nrms < 0.01 and ideal.thd_added < 1e-3 and ideal.stability < 1e-3
    lagging = tune.measure({**sine, 'rig_sim': {'actuator.model': 'delay', 'actuator.delay': 0.01}})
    assert lagging.nrms > 10 * ideal.nrms and lagging.stability > 10 * ideal.stability
    step = {'numerical': {'excitation.type': 'step', 'excitation.amplitude': 20.0, 'duration': 3.0},
            'rig_sim': {'actuator.model': 'ideal'}, 'passivity': {'b': 1.0}}
    settled = tune.measure(step)
    # the sampled loop's own phase error shows on a lightly damped step: the ideal actuator settles
    # within a fifth of the emulated system's time
    assert settled.settling_error < 0.2 and settled.distortion == settled.nrms + settled.settling_error
    slow = tune.measure({**step, 'passivity': {'b': 1.0}, 'rig_sim': {'actuator.model': 'delay',
                                                                       'actuator.delay': 0.01}})
    assert slow.settling_error > 2 * settled.settling_error


def test_the_specimen_energy_scale_is_the_spring_energy() -> None:
    x = 0.01 * np.sin(np.linspace(0.0, 3.0, 3001))
    assert tune.specimen_energy_scale(x, lambda u: 2000.0 * u) == pytest.approx(0.5 * 2000.0 * 0.01 ** 2, rel=1e-5)


def test_the_default_corners_are_the_eight_of_three_groups() -> None:
    corners = tune.corners_of(tune.DEFAULT_GROUPS)
    assert len(corners) == 8 and len({c.name for c in corners}) == 8
    values = {'rig_sim': {'friction.coulomb': 5.0, 'friction.static': 15.0, 'actuator.kp': 300.0,
                          'actuator.kv': 400.0, 'specimen.stiffness': 2130.0, 'specimen.cubic_stiffness': 1.4e6}}
    high = tune.corner_config({}, corners[0], values)['rig_sim']
    assert high['friction.coulomb'] == pytest.approx(5.5) and high['specimen.cubic_stiffness'] == pytest.approx(1.54e6)


@pytest.mark.parametrize(('make', 'message'), [
    (lambda: tune.Weights(0.0, 0.0), 'both zero'),
    (lambda: tune.Weights(float('nan'), 1.0), 'finite'),
    (lambda: tune.Weights(-1.0, 1.0), '>= 0'),
    (lambda: tune.check_range(10.0, 1.0), '0 < LOW < HIGH'),
    (lambda: tune.check_range(-1.0, 5.0), '0 < LOW < HIGH'),
    (lambda: tune.check_test({}), 'no excitation'),
    (lambda: tune.check_test({'numerical': {'mode': 'displacement', 'excitation.type': 'sine',
                                            'excitation.amplitude': 0.001}}), 'displacement'),
    (lambda: tune.read_groups('f: {parameters: [rig_sim.friction.colomb], spread: 0.1}'), "did you mean"),
    (lambda: tune.read_groups('f: {parameters: [rig_sim.friction.coulomb], spread: 2}'), 'in \\(0, 1\\)'),
    (lambda: tune.read_groups('f: {parameters: [rig_sim.friction.model], spread: 0.1}'), 'not a number'),
])
def test_bad_input_is_one_clear_error(make, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match=message) as error:
        make()
    assert '\n' not in str(error.value)
