"""Physics of the whole loop with the monolithic reference (same cores as the nodes, no ROS)."""

from __future__ import annotations

import numpy as np
import pytest

from rtht_analysis.reference import run_reference, summarise

SINE = {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0, 'duration': 4.0}
STEP = {'excitation.type': 'step', 'excitation.amplitude': 10.0, 'duration': 5.0}


def _linear(model: str, stiffness: float = 2130.0, **extra: object) -> dict[str, object]:
    return {'actuator.model': model, 'specimen.model': 'linear', 'specimen.stiffness': stiffness, **extra}


def test_ideal_actuator_without_passivity_adds_almost_no_energy() -> None:
    run = run_reference({'numerical': SINE, 'rig_sim': _linear('ideal'), 'passivity': {'b': 0.0}})
    energy = run.traces['energy']
    assert run.outcome == 'finished'
    assert np.max(np.abs(energy['delta_e'])) < 1e-2 * np.max(energy['e_physical'])


def test_a_3ms_delay_adds_positive_energy() -> None:
    ideal = run_reference({'numerical': SINE, 'rig_sim': _linear('ideal'), 'passivity': {'b': 0.0}})
    delayed = run_reference({'numerical': SINE, 'rig_sim': _linear('delay'), 'passivity': {'b': 0.0}})
    delta_e = delayed.traces['energy']['delta_e']
    assert delta_e[-1] > 0.1
    assert delta_e[-1] > 100 * abs(ideal.traces['energy']['delta_e'][-1])
    # Injected energy grows steadily: positive at every late sample.
    assert np.all(delta_e[len(delta_e) // 2:] > 0)


def test_paper_section_4_stiff_linear_specimen_diverges_without_passivity_control() -> None:
    run = run_reference({'numerical': STEP, 'rig_sim': _linear('delay', 20000.0), 'passivity': {'b': 0.0}})
    assert run.outcome == 'aborted'
    assert 'rig_sim: force limit 625 N exceeded' in run.reason  # 20 N/mm: 625 N at 31 mm, before the stroke
    assert run.steps < 1000


@pytest.mark.parametrize('gain', [100.0, 1000.0])
def test_paper_section_4_passivity_control_keeps_it_bounded(gain: float) -> None:
    run = run_reference({'numerical': STEP, 'rig_sim': _linear('delay', 20000.0), 'passivity': {'b': gain}})
    x_p = run.traces['physical_feedback']['x']
    assert run.outcome == 'finished'
    assert np.max(np.abs(x_p)) < 0.03
    # The oscillation decays: the last second is smaller than the first.
    assert np.ptp(x_p[-1000:]) < 0.5 * np.ptp(x_p[:1000])


def test_gains_switch_at_the_requested_step() -> None:
    run = run_reference({'numerical': SINE, 'rig_sim': _linear('delay'), 'passivity': {'b': 0.0}},
                        gains={1500: 25.0})
    gain = run.traces['energy']['gain']
    assert np.all(gain[:1500] == 0.0) and np.all(gain[1500:] == 25.0)
    assert np.all(run.traces['passivity_damping']['damper_rate'][:1500] == 0.0)
    assert np.any(run.traces['passivity_damping']['damper_rate'][1500:] > 0.0)


def test_paper_section_5_1_cubic_sweep_servo_unstable_at_b0_stable_with_b() -> None:
    """The demo's experiment, cut to the part where the b = 0 test loses stability."""
    sweep = {'excitation.type': 'sweep', 'excitation.amplitude': 15.0, 'duration': 14.0,
             'excitation.sweep_duration': 50.0}
    unstable = summarise(run_reference({'numerical': sweep, 'rig_sim': {'actuator.model': 'servo'},
                                        'passivity': {'b': 0.0}}))
    stable = summarise(run_reference({'numerical': sweep, 'rig_sim': {'actuator.model': 'servo'},
                                      'passivity': {'b': 25.0}}))
    assert unstable['outcome'] == 'aborted' and 'displacement limit' in unstable['reason']
    assert stable['outcome'] == 'finished' and stable['peak_abs_x_physical'] < 0.04


def test_the_peak_of_a_run_aborted_on_the_stroke_is_the_position_its_reason_names() -> None:
    """The crossing position is never published as feedback: the summary's peak includes it, so the
    summary and the abort reason tell one peak."""
    import re

    sweep = {'excitation.type': 'sweep', 'excitation.amplitude': 15.0, 'duration': 14.0,
             'excitation.sweep_duration': 50.0}
    run = run_reference({'numerical': sweep, 'rig_sim': {'actuator.model': 'servo'}, 'passivity': {'b': 0.0}})
    summary = summarise(run)
    named = float(re.search(r'x_P = (\S+) m', summary['reason']).group(1))  # type: ignore[union-attr]
    assert abs(named) > 0.05 > np.max(np.abs(run.traces['physical_feedback']['x']))
    assert summary['peak_abs_x_physical'] == abs(named)
