"""The linear MDOF numerical substructure: model files, ground-motion records and the exact step.

Independent truths: ``scipy.signal.cont2discrete`` (ZOH) of the continuous state space, an
ODE solve (``scipy.integrate.solve_ivp``) of the held-input system, textbook modal and Rayleigh
damping, and today's single-DOF core.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, io, signal

from rtht_common.errors import ConfigError, NonFiniteError, TestAborted
from rtht_numerical import config as numerical_config
from rtht_numerical.excitation import Excitation
from rtht_numerical.ground import G, GroundRecord, RecordError, load_record
from rtht_numerical.mdof import LinearSubstructure
from rtht_numerical.structure import ModelError, build_model, load_model, modes_of
from rtht_numerical.substructure import NumericalSubstructure

RATE = 1000.0
#: A three-storey shear frame (1000 kg floors, 1.2e6 N/m storeys), the benchmark's size.
MASS = np.diag([1000.0, 1000.0, 1000.0])
STIFFNESS = 1.2e6 * np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])


def frame(**extra: object) -> dict:
    return {'mass': MASS.tolist(), 'stiffness': STIFFNESS.tolist(), 'damping': {'modal': [0.05]},
            'interface_dof': 0, 'physical': {'stiffness': 4.0e5}, **extra}


def _state_space(model, damper_rate: float = 0.0):
    m, c, k = model.numerical()
    n = model.size
    e = np.eye(n)[model.interface]
    c = c + damper_rate * np.outer(e, e)
    inverse = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ k, -inverse @ c]])
    b = np.vstack([np.zeros((n, 3)), inverse @ np.column_stack([model.load, -e, -(model.mass @ model.influence)])])
    return a, b


def test_the_step_is_the_zero_order_hold_of_the_continuous_system() -> None:
    model = build_model(frame())
    core = LinearSubstructure(model=model, rate=RATE, excitation=Excitation(kind='sine', amplitude=500.0,
                                                                            frequency=3.0))
    for damper_rate in (0.0, 250.0):
        a, b = _state_space(model, damper_rate)
        phi, gamma, *_ = signal.cont2discrete((a, b, np.eye(6), np.zeros((6, 3))), 1.0 / RATE, method='zoh')
        ours_phi, ours_gamma = core._matrices(damper_rate)  # noqa: SLF001
        np.testing.assert_allclose(ours_phi, phi, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(ours_gamma, gamma, rtol=1e-10, atol=1e-16)


def test_the_step_against_an_ode_solve_with_held_inputs() -> None:
    """200 steps with a sine force, a varying load-cell force and a damper rate switched on half way, each
    held over its step, against solve_ivp of the same system step by step (rtol 1e-10)."""
    model = build_model(frame())
    excitation = Excitation(kind='sine', amplitude=800.0, frequency=4.0)
    core = LinearSubstructure(model=model, rate=RATE, excitation=excitation)
    z = np.zeros(6)
    for j in range(200):
        f_p = 300.0 * math.sin(0.05 * j)
        c_d = 0.0 if j < 100 else 400.0
        a, b = _state_space(model, c_d)
        u = np.array([excitation.value(j / RATE), f_p, 0.0])
        solution = integrate.solve_ivp(lambda _t, y, a=a, b=b, u=u: a @ y + b @ u, (0.0, 1.0 / RATE), z,
                                       rtol=1e-12, atol=1e-15, method='DOP853')
        z = solution.y[:, -1]
        core.advance(f_p, c_d)
    np.testing.assert_allclose(core.displacements, z[:3], rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(core.velocities, z[3:], rtol=1e-8, atol=1e-12)


def test_the_displacement_limit_names_the_floor_that_passed_it_and_a_bad_state_is_refused() -> None:
    """A force on the top floor of the frame: the first floor to pass ``limits.displacement`` is named (by its
    ``dof_names``), with its |x| and the step; the state is left as it was. A non-finite force is refused."""
    model = build_model(frame(dof_names=['first', 'second', 'roof'], load=[0.0, 0.0, 1.0]))
    core = LinearSubstructure(model=model, rate=RATE, excitation=Excitation(kind='step', amplitude=2.0e4),
                              displacement_limit=0.01)
    with pytest.raises(TestAborted, match=r'\|x\| of roof = 0\.010\d* m exceeds limits\.displacement 0\.01 m '
                                          r'at step \d+$') as aborted:
        for _ in range(2000):
            core.advance(0.0, 0.0)
    kept = core.displacements
    assert np.max(np.abs(kept)) <= 0.01 and f'at step {core.step_index + 1}' in str(aborted.value)
    assert core.sample().dof_x == tuple(kept.tolist()) and core.sample().x == kept[0]
    with pytest.raises(NonFiniteError, match='physical feedback force f_P is not finite'):
        core.advance(math.inf, 0.0)
    assert np.array_equal(core.displacements, kept)


def _sdof_run(core, steps: int = 3000) -> list[tuple[float, float]]:
    out = []
    for j in range(steps):
        f_p = 2130.0 * core.x + 0.3 * math.sin(0.01 * j)  # a spring-like load-cell force, not the core's own
        core.advance(f_p, 0.0 if j % 700 < 350 else 12.5 * (1 + j % 5))
        out.append((core.x, core.v))
    return out


def test_a_one_dof_model_is_todays_single_dof_core() -> None:
    """The paper's test as a one-DOF model file (M = 1, K = 1000 + 2130 with k_P = 2130 N/m): bit for bit
    through the closed form, 1e-12 relative through the matrix exponential."""
    excitation = Excitation(kind='sine', amplitude=10.0, frequency=5.0)
    model = build_model({'mass': [[1.0]], 'stiffness': [[3130.0]], 'damping': [[10.0]], 'interface_dof': 0,
                         'physical': {'stiffness': 2130.0}})
    today = _sdof_run(NumericalSubstructure(mass=1.0, damping=10.0, stiffness=1000.0, rate=RATE,
                                            excitation=excitation))
    closed = _sdof_run(LinearSubstructure(model=model, rate=RATE, excitation=excitation))
    assert closed == today
    general = np.array(_sdof_run(LinearSubstructure(model=model, rate=RATE, excitation=excitation, closed_form=False)))
    scale = np.max(np.abs(np.array(today)), axis=0)
    assert float(np.max(np.abs(general - np.array(today)) / scale)) < 1e-12


def test_modal_and_rayleigh_damping_give_the_ratios_asked() -> None:
    modal = build_model(frame(damping={'modal': [0.02, 0.03, 0.05]}))
    np.testing.assert_allclose(modal.modes().ratios, [0.02, 0.03, 0.05], rtol=1e-9)
    rayleigh = build_model(frame(damping={'rayleigh': [0.02, 0.04], 'modes': [0, 2]}))
    ratios = rayleigh.modes().ratios
    assert ratios[0] == pytest.approx(0.02, rel=1e-9) and ratios[2] == pytest.approx(0.04, rel=1e-9)
    # The undamped frequencies of the 3-storey frame: w^2 = (k/m) 2 (1 - cos((2r - 1) pi / 7)).
    expected = [math.sqrt(1.2e3 * 2.0 * (1.0 - math.cos((2 * r - 1) * math.pi / 7.0))) / (2 * math.pi)
                for r in (1, 2, 3)]
    undamped = modes_of(MASS, np.zeros((3, 3)), STIFFNESS).frequencies
    np.testing.assert_allclose(undamped, expected, rtol=1e-9)


def test_numerical_and_physical_make_the_whole_structure() -> None:
    model = build_model(frame(physical={'mass': 50.0, 'damping': 100.0, 'stiffness': 4.0e5}))
    m, c, k = model.numerical()
    e = np.outer([1, 0, 0], [1, 0, 0])
    np.testing.assert_allclose(m + 50.0 * e, model.mass)
    np.testing.assert_allclose(c + 100.0 * e, model.damping)
    np.testing.assert_allclose(k + 4.0e5 * e, model.stiffness)
    assert 'numerical substructure modes' in model.describe()


@pytest.mark.parametrize('suffix', ['.yaml', '.npz', '.mat'])
def test_the_three_file_formats_give_the_same_model(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f'frame{suffix}'
    if suffix == '.yaml':
        path.write_text(yaml.safe_dump(frame()))
    elif suffix == '.npz':
        np.savez(path, mass=MASS, stiffness=STIFFNESS, damping_ratios=np.array([0.05]), interface_dof=0,
                 physical=np.array([0.0, 0.0, 4.0e5]))
    else:  # MATLAB names, as the RTHS benchmark's building cases
        io.savemat(path, {'M': MASS, 'K': STIFFNESS, 'zetas': np.array([[0.05, 0.05, 0.05]]), 'interface_dof': 0,
                          'physical': np.array([0.0, 0.0, 4.0e5])})
    model = load_model(path)
    reference = build_model(frame())
    np.testing.assert_allclose(model.damping, reference.damping, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(model.numerical()[2], reference.numerical()[2])


BAD_MODELS = [
    ({'stiffness': STIFFNESS.tolist()}, 'needs mass and stiffness'),
    (frame(mass=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), 'square matrix'),
    (frame(stiffness=[[1.0, 0.0], [0.0, 1.0]]), 'stiffness is 2x2; mass is 3x3'),
    (frame(stiffness=(STIFFNESS + np.triu(np.ones((3, 3)), 1) * 1e3).tolist()), 'stiffness must be symmetric'),
    (frame(mass=np.diag([1000.0, 0.0, 1000.0]).tolist()), 'mass must be positive definite'),
    (frame(stiffness=(-STIFFNESS).tolist()), 'stiffness must be positive semi-definite'),
    (frame(interface_dof=3), 'interface_dof must be an integer in 0..2'),
    (frame(interface_dof=None), 'interface_dof'),
    (frame(mass=[[1000.0, 0.0, 0.0], [0.0, float('nan'), 0.0], [0.0, 0.0, 1000.0]]), 'not finite'),
    (frame(physical={'stiffness': 5.0e6}), 'K_N'),
    (frame(physical={'mass': 2000.0}), 'M_N'),
    (frame(damping={'modal': [0.05, 0.05]}), 'one ratio >= 0 per mode'),
    (frame(influence=[1.0, 1.0]), 'influence has 2 entries'),
    (frame(damping={'viscous': 3}), 'damping must be a matrix'),
    (frame(damping={'modal': 'abc'}), 'modal damping must be numbers'),
    (frame(damping={'rayleigh': [0.02, 0.02], 'modes': ['a', 'b']}), 'Rayleigh modes must be numbers'),
    (frame(damping={'rayleigh': [0.02, 0.02], 'modes': [0.5, 1]}), 'Rayleigh modes must be integers'),
    (frame(physical='x'), 'physical must be numbers'),
]


@pytest.mark.parametrize(('fields', 'message'), BAD_MODELS)
def test_every_bad_model_is_refused_in_one_line(tmp_path: Path, fields: dict, message: str) -> None:
    if fields.get('interface_dof', 0) is None:
        fields = {k: v for k, v in fields.items() if k != 'interface_dof'}
    path = tmp_path / 'model.yaml'
    path.write_text(yaml.safe_dump(fields))
    with pytest.raises(ModelError, match=message) as caught:
        load_model(path)
    assert '\n' not in str(caught.value) and str(path) in str(caught.value)


@pytest.mark.parametrize(('text', 'number'), [('1e3', 1000.0), ('1.4e6', 1.4e6), ('-2.5E-3', -2.5e-3),
                                              ('1_000', 1000.0)])
def test_numbers_as_people_write_them_in_a_model_file(tmp_path: Path, text: str, number: float) -> None:
    """The rule of params files and ``--set``: ``1e3`` is a number (YAML 1.1 alone reads it as text)."""
    path = tmp_path / 'model.yaml'
    magnitude = text.lstrip('-')
    path.write_text(f'mass: [[{magnitude}]]\nstiffness: [[{magnitude}]]\ninterface_dof: 0\ninfluence: [{text}]\n')
    model = load_model(path)
    assert model.mass[0, 0] == abs(number) and model.stiffness[0, 0] == abs(number)
    assert model.influence[0] == number


def test_a_ragged_matrix_names_its_row_and_how_many_numbers_it_needs(tmp_path: Path) -> None:
    path = tmp_path / 'model.yaml'
    path.write_text('mass:\n  - [1.0, 0.0, 0.0]\n  - [0.0, 1.0]\n  - [0.0, 0.0, 1.0]\n'
                    'stiffness: [[2, -1, 0], [-1, 2, -1], [0, -1, 1]]\ninterface_dof: 0\n')
    with pytest.raises(ModelError) as caught:
        load_model(path)
    assert str(caught.value) == (f'{path}:3: mass row 2 has 2 numbers; 3 rows make a 3x3 matrix, so each row '
                                 'needs 3')
    path.write_text('mass: [[1.0, 0.0], [0.0, 1.0]]\nstiffness:\n  - [2.0, -1.0]\n  - [-1.0, 1.0e3x]\n'
                    'interface_dof: 0\n')
    with pytest.raises(ModelError) as caught:
        load_model(path)
    assert str(caught.value) == f"{path}:4: stiffness row 2, column 2: '1.0e3x' is not a number"


def test_bad_model_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match='not found'):
        load_model(tmp_path / 'missing.yaml')
    (tmp_path / 'm.txt').write_text('1')
    with pytest.raises(ModelError, match='unknown model format'):
        load_model(tmp_path / 'm.txt')
    (tmp_path / 'bad.yaml').write_text('mass: [[1, 2]\n')
    with pytest.raises(ModelError, match='not valid YAML'):
        load_model(tmp_path / 'bad.yaml')


def _at2(path: Path, values: list[float], dt: float = 0.01, npts: int | None = None) -> Path:
    lines = ['PEER NGA STRONG MOTION DATABASE RECORD', 'TEST RECORD', 'ACCELERATION TIME SERIES IN UNITS OF G',
             f'NPTS=  {len(values) if npts is None else npts}, DT=   {dt:.4f} SEC']
    lines += ['  '.join(f'{v:.7E}' for v in values[i:i + 5]) for i in range(0, len(values), 5)]
    path.write_text('\n'.join(lines) + '\n')
    return path


def test_a_peer_record_is_read_in_g_scaled_and_sampled_linearly(tmp_path: Path) -> None:
    values = [0.0, 0.1, -0.2, 0.05, 0.3, 0.0, -0.1]
    record = load_record(_at2(tmp_path / 'r.AT2', values), units='g', scale=2.0, trailing_zeros=1.0, duration=1.0)
    assert record.times[-1] == pytest.approx(0.06)
    assert record.at(0.015) == pytest.approx(2.0 * G * (-0.05))  # half way between 0.1 g and -0.2 g
    sampled = record.sampled(1000.0, 100)
    assert sampled[10] == pytest.approx(2.0 * G * 0.1) and sampled[80] == 0.0
    text = tmp_path / 'r.csv'
    text.write_text('# time, acceleration (m/s^2)\n0, 0\n0.5, 1.5\n1.0, 0\n')
    assert load_record(text, units='m/s^2').at(0.25) == pytest.approx(0.75)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-50.0, 50.0, allow_nan=False), min_size=2, max_size=40),
       st.lists(st.floats(1e-4, 0.5), min_size=2, max_size=40), st.integers(0, 2 ** 31))
def test_a_records_value_is_numpys_interpolation_to_the_last_bit(values, steps, seed) -> None:
    """``GroundRecord.at`` (Python floats, bisection) against ``numpy.interp``, with ``==``: at random
    times, on the record's points, at both ends and outside it."""
    size = min(len(values), len(steps))
    times = np.cumsum(np.array(steps[:size])) - steps[0]
    record = GroundRecord(times=times, acceleration=np.array(values[:size]))
    rng = np.random.default_rng(seed)
    probes = [*rng.uniform(times[0] - 0.1, times[-1] + 0.1, 30).tolist(), *times.tolist(),
              float(np.nextafter(times[-1], -np.inf)), float(np.nextafter(times[0], np.inf))]
    for t in probes:
        inside = times[0] <= t <= times[-1]
        assert record.at(t) == (float(np.interp(t, times, record.acceleration)) if inside else 0.0), t


def test_the_benchmark_mat_layout_is_read(tmp_path: Path) -> None:
    t = np.arange(0.0, 2.0, 0.02)
    io.savemat(tmp_path / 'ElCentro.mat', {'ElCentroAccel': np.vstack([t, np.sin(t)])})
    record = load_record(tmp_path / 'ElCentro.mat', units='m/s^2')
    assert record.at(1.0) == pytest.approx(math.sin(1.0), rel=1e-9)


@pytest.mark.parametrize(('writer', 'message'), [
    (lambda p: p, 'not found'),
    (lambda p: (p.write_text(''), p)[1], 'empty'),
    (lambda p: (p.write_text('0 1 2\n1 2 3\n'), p)[1], 'has 3 columns'),
    (lambda p: (p.write_text('0 1\n0.2 2\n0.1 3\n'), p)[1], 'time must increase'),
    (lambda p: (p.write_text('0 1\n0.1 nan\n0.2 3\n'), p)[1], 'not finite'),
    (lambda p: (p.write_text('0 1\n0.1 2\n'), p)[1], 'before the test'),
    (lambda p: (p.write_text('# only a comment\n'), p)[1], 'empty'),
], ids=['missing', 'empty', 'columns', 'time', 'finite', 'short', 'comments_only'])
def test_every_bad_record_is_refused_in_one_line(tmp_path: Path, writer, message: str) -> None:
    path = writer(tmp_path / 'record.txt')
    with pytest.raises(RecordError, match=message) as caught:
        load_record(path, units='m/s^2', duration=5.0)
    assert '\n' not in str(caught.value)


def test_a_peer_record_with_a_wrong_header_or_unit_is_refused(tmp_path: Path) -> None:
    with pytest.raises(RecordError, match='NPTS=3 but the file holds 2'):
        load_record(_at2(tmp_path / 'a.AT2', [0.0, 0.1], npts=3))
    with pytest.raises(RecordError, match='in g'):
        load_record(_at2(tmp_path / 'b.AT2', [0.0, 0.1]), units='m/s^2')


def test_ground_motion_loads_the_whole_structures_mass(tmp_path: Path) -> None:
    """Rigid structure check: a constant a_g on a free-standing frame (no stiffness to ground at the top)
    pushes every floor with -M i a_g; with the physical mass share at the interface, that DOF is pushed
    by the whole mass there (m_N + m_P) a_g, the numerical mass being m_N."""
    path = tmp_path / 'g.txt'
    path.write_text('0 1.0\n10 1.0\n')
    record = load_record(path, units='m/s^2', duration=1.0)
    model = build_model({'mass': [[3.0]], 'stiffness': [[0.0]], 'interface_dof': 0, 'physical': {'mass': 1.0}})
    core = LinearSubstructure(model=model, rate=RATE, excitation=Excitation(kind='ground_motion'), ground=record)
    for _ in range(1000):
        core.advance(0.0, 0.0)
    # x'' = -(3 / 2) a_g on the 2 kg numerical mass: x(1 s) = -0.75 m.
    assert core.x == pytest.approx(-0.75, rel=1e-9)


def test_the_params_build_the_cores(tmp_path: Path) -> None:
    from rtht_common.params import resolve

    path = tmp_path / 'frame.yaml'
    path.write_text(yaml.safe_dump(frame()))
    values = resolve(numerical_config.PARAMETERS, {'model': 'linear', 'model_file': str(path)})
    core = numerical_config.build_core(values)
    assert isinstance(core, LinearSubstructure) and core.size == 3
    today = numerical_config.build_core(resolve(numerical_config.PARAMETERS, {}))
    assert isinstance(today, NumericalSubstructure)
    with pytest.raises(ConfigError, match='needs a model file'):
        numerical_config.build_core(resolve(numerical_config.PARAMETERS, {'model': 'linear'}))
    with pytest.raises(ConfigError, match='needs a record file'):
        numerical_config.build_core(resolve(numerical_config.PARAMETERS, {'excitation.type': 'ground_motion'}))

