"""The analysis of a linear MDOF numerical substructure: the monolithic structure and the loop's boundary.

Independent truths: ``scipy.signal.lsim`` of the whole structure's state space (the monolithic
reference is a ``solve_ivp`` of its own equations), the single-DOF loop for a one-DOF model file,
and runs of the reference loop either side of the boundary ``rtht margins`` gives.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal

from rtht_analysis.emulated import emulated_displacement, emulated_structure
from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.margins import sampled_loop
from rtht_analysis.reference import run_reference
from rtht_numerical.ground import load_record
from rtht_numerical.structure import load_model

CONFIG = Path(__file__).resolve().parents[2] / 'rtht_bringup' / 'config'
FRAME = CONFIG / 'models' / 'three_storey.yaml'
PULSE = CONFIG / 'records' / 'pulse_0.05g.txt'


def frame_values(**numerical: object) -> dict:
    return resolve_graph({'numerical': {'model': 'linear', 'model_file': str(FRAME), 'excitation.type': 'ground_motion',
                                        'excitation.record': str(PULSE), 'excitation.trailing_zeros': 2.0,
                                        'duration': 2.0, **numerical},
                          'rig_sim': {'specimen.model': 'linear', 'specimen.stiffness': 1000.0}}, LOOP_NODES)


def test_the_monolithic_structure_against_lsim_of_the_whole_structure() -> None:
    """With the specimen the model file's share (linear, 1 kN/m) the monolithic structure is the file's whole
    M, C, K; lsim (linear interpolation of the input between samples, exact for the record's piecewise
    linear acceleration) of its state space agrees to 1e-7 of the peak."""
    values = frame_values()
    steps = 2000
    ours = emulated_structure(values, steps)
    model = load_model(FRAME)
    n = model.size
    inverse = np.linalg.inv(model.mass)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ model.stiffness, -inverse @ model.damping]])
    b = np.vstack([np.zeros((n, 1)), (-model.influence)[:, None]])  # M^-1 (-M i) a_g = -i a_g
    times = np.arange(steps) / 1000.0
    ground = load_record(PULSE, units='g', trailing_zeros=2.0)
    _, _, states = signal.lsim((a, b, np.eye(2 * n), np.zeros((2 * n, 1))), ground.sampled(1000.0, steps), times)
    scale = float(np.max(np.abs(states[:, :n])))
    assert scale > 1e-4
    np.testing.assert_allclose(ours, states[:, :n], atol=1e-7 * scale)
    assert np.array_equal(emulated_displacement(values, steps), ours[:, model.interface])


def test_the_exact_piecewise_linear_path_is_solve_ivps_with_kinks_between_samples_and_a_jump_at_the_end(
        tmp_path: Path) -> None:
    """A record with its points between the loop's samples (every 13.7 ms) and a last value that is not zero
    (so the acceleration drops to zero inside a period), trailing zeros after it: the exact path of the
    monolithic structure against ``solve_ivp`` of the same equations (DOP853, steps no longer than the
    record's), to 1e-7 of the peak, over the shaking and the free vibration."""
    rng = np.random.default_rng(11)
    record = tmp_path / 'kinks.txt'
    times, accelerations = (0.0137 * np.arange(60)).tolist(), rng.uniform(-2.0, 2.0, 60).tolist()
    record.write_text(''.join(f'{t!r} {a!r}\n' for t, a in zip(times, accelerations, strict=True)))
    values = frame_values(**{'excitation.record': str(record), 'excitation.record_units': 'm/s^2',
                             'excitation.trailing_zeros': 1.5, 'duration': 2.0})
    exact, integrated = emulated_structure(values, 2000), emulated_structure(values, 2000, exact=False)
    scale = float(np.max(np.abs(integrated)))
    assert scale > 1e-5
    np.testing.assert_allclose(exact, integrated, rtol=0, atol=1e-7 * scale)


def test_a_one_dof_model_file_has_the_single_dof_loops_boundary(tmp_path: Path) -> None:
    path = tmp_path / 'one.yaml'
    path.write_text(yaml.safe_dump({'mass': [[1.0]], 'stiffness': [[3130.0]], 'damping': [[10.0]],
                                    'interface_dof': 0, 'physical': {'stiffness': 2130.0}}))
    for actuator in ('servo', 'tf2'):
        sdof = sampled_loop({'rig_sim': {'actuator.model': actuator}}).critical_stiffness()
        one = sampled_loop({'numerical': {'model': 'linear', 'model_file': str(path)},
                            'rig_sim': {'actuator.model': actuator}}).critical_stiffness()
        assert one == pytest.approx(sdof, rel=1e-6)


def _envelope_growth(config: dict) -> float:
    run = run_reference(config)
    x = run.traces['physical_feedback']['x']
    windows = [float(np.max(np.abs(x[i:i + 1000]))) for i in range(0, x.size - 999, 1000)]
    return math.log(windows[-1] / windows[2]) / (len(windows) - 3)  # per second, after the kick


@pytest.mark.parametrize(('actuator', 'published'), [('tf2', 1392.2), ('servo', 1700.7)])
@pytest.mark.parametrize('factor', [0.85, 1.15])
def test_the_frames_boundary_against_runs_of_the_loop(factor: float, actuator: str, published: float) -> None:
    """The example frame (b = 0) with the paper's G(s) and the default servo: rtht margins' critical
    stiffness k_crit (the README's 1.39 and 1.70 N/mm); a linear specimen of 0.85 k_crit kicked at the
    interface decays, one of 1.15 k_crit grows."""
    rig = {'actuator.model': actuator, 'specimen.model': 'linear'}
    numerical = {'model': 'linear', 'model_file': str(FRAME)}
    critical = sampled_loop({'numerical': numerical, 'rig_sim': rig}).critical_stiffness()
    assert critical == pytest.approx(published, rel=1e-3)
    growth = _envelope_growth({'numerical': {**numerical, 'excitation.type': 'impulse', 'excitation.amplitude': 50.0,
                                             'excitation.pulse_width': 0.01, 'duration': 10.0},
                               'rig_sim': {**rig, 'specimen.stiffness': factor * critical},
                               'passivity': {'b': 0.0}})
    assert (growth > 0.0) == (factor > 1.0), growth


def test_todays_test_through_a_one_dof_model_file_is_the_same_run(tmp_path: Path) -> None:
    """The paper's section 4 test (servo with friction, passivity on) with the numerical substructure given
    as a one-DOF model file: every trace of the reference loop equal, bit for bit (the same code path)."""
    path = tmp_path / 'one.yaml'
    path.write_text(yaml.safe_dump({'mass': [[1.0]], 'stiffness': [[3130.0]], 'damping': [[10.0]],
                                    'interface_dof': 0, 'physical': {'stiffness': 2130.0}}))
    base = {'numerical': {'excitation.type': 'sweep', 'excitation.amplitude': 15.0, 'excitation.f_start': 5.0,
                          'excitation.f_end': 15.0, 'excitation.sweep_duration': 2.0, 'duration': 2.0},
            'rig_sim': {'friction.coulomb': 3.0, 'specimen.model': 'cubic'}, 'passivity': {'b': 25.0}}
    today = run_reference(base)
    model = run_reference({**base, 'numerical': {**base['numerical'], 'model': 'linear', 'model_file': str(path)}})
    for topic, trace in today.traces.items():
        for name, values in trace.items():
            assert np.array_equal(model.traces[topic][name], values), f'{topic}.{name}'
    assert model.dofs['x'].shape == (2000, 1)


def test_the_describing_function_refuses_a_model_file() -> None:
    from rtht_analysis.describing import describing_analysis
    from rtht_common.errors import ConfigError

    with pytest.raises(ConfigError, match='single-DOF'):
        describing_analysis(frame_values(), amplitudes=(1e-3,), sweep_amplitudes=None)
