"""Time-domain passivity (``passivity.method: po_pc``) on the reference loop, and the paper's law unchanged."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from rtht_analysis.reference import run_reference
from rtht_common.errors import ConfigError
from rtht_passivity.observer import TimeDomainPassivity, po_pc_rate

DELAY_STEP = {'numerical': {'excitation.type': 'step', 'excitation.amplitude': 10.0, 'duration': 2.0},
              'rig_sim': {'actuator.model': 'delay', 'actuator.delay': 0.003, 'specimen.model': 'linear',
                          'specimen.stiffness': 20000.0}}
RATE = 1000.0


def test_alpha_is_hannaford_and_ryus_damper_on_a_recorded_trace() -> None:
    """Recompute alpha by hand at every step of a recorded run: delta_e / (dT v_N^2) beyond the dead band,
    clipped at max_rate with the rest carried; and it acts on the numerical substructure the next period."""
    dead_band, max_rate = 1e-4, 5000.0
    run = run_reference({**DELAY_STEP, 'passivity': {'method': 'po_pc', 'po_pc.dead_band': dead_band,
                                                      'po_pc.max_rate': max_rate}})
    assert run.outcome == 'finished', run.reason
    energy, state = run.traces['energy'], run.traces['numerical_state']
    dt = 1.0 / RATE
    clipped = acted = 0
    for j, (delta_e, v) in enumerate(zip(energy['delta_e'], state['v'], strict=False)):
        if delta_e <= dead_band:
            alpha, carried = 0.0, 0.0
        elif delta_e / (dt * v * v) < max_rate:
            alpha, carried = delta_e / (dt * v * v), 0.0
        else:
            alpha, carried = max_rate, delta_e - max_rate * v * v * dt
            clipped += 1
        acted += alpha > 0.0
        assert energy['damper_rate'][j] == pytest.approx(alpha, rel=1e-12, abs=0.0), j
        assert energy['carried_energy'][j] == pytest.approx(carried, rel=1e-9, abs=1e-15), j
    assert acted > 100 and clipped > 0  # the trace exercises both branches
    # c_D[j] is what the numerical substructure applies over the next period (its state j+1 echoes it)
    assert np.array_equal(state['damper_rate'][1:], energy['damper_rate'][:-1])
    assert np.all(energy['gain'] == 0.0)  # no gain acts under PO/PC


def test_po_pc_keeps_the_delayed_stiff_loop_passive_where_b_0_diverges() -> None:
    """Independent truth: the paper's section 4 loop grows without passivity control; PO/PC holds it,
    its delta_e bounded by the energy one clipped step can leave (no gain chosen)."""
    unstable = run_reference({**DELAY_STEP, 'passivity': {'b': 0.0}})
    controlled = run_reference({**DELAY_STEP, 'passivity': {'method': 'po_pc'}})
    assert unstable.outcome == 'aborted'
    assert controlled.outcome == 'finished'
    assert np.max(controlled.traces['energy']['delta_e']) < 0.05 * np.max(unstable.traces['energy']['delta_e'])


def test_po_pc_acts_on_under_1_percent_of_the_steps_of_a_passive_loop() -> None:
    """Ideal actuator: x_P = x_N, the transfer system adds no energy; the dead band leaves the
    observer's discretisation alone (under 1 % of steps), where a zero dead band acts on it."""
    sweep = {'excitation.type': 'sweep', 'excitation.amplitude': 15.0, 'excitation.f_start': 0.1,
             'excitation.f_end': 20.0, 'excitation.sweep_duration': 10.0, 'duration': 10.0}
    ideal = {'actuator.model': 'ideal', 'specimen.model': 'linear', 'specimen.stiffness': 2130.0}
    with_band = run_reference({'numerical': sweep, 'rig_sim': ideal, 'passivity': {'method': 'po_pc'}})
    acting = np.mean(with_band.traces['energy']['damper_rate'] > 0.0)
    assert with_band.outcome == 'finished' and acting < 0.01
    without = run_reference({'numerical': sweep, 'rig_sim': ideal,
                             'passivity': {'method': 'po_pc', 'po_pc.dead_band': 0.0}})
    assert np.mean(without.traces['energy']['damper_rate'] > 0.0) > acting


def test_the_clip_may_not_exceed_the_abort_limit_and_b_is_validated_but_unused() -> None:
    with pytest.raises(ConfigError, match='exceeds limits.damper_rate'):
        TimeDomainPassivity(rate=RATE, dead_band=0.0, max_rate=2e5, damper_rate_limit=1e5)
    with pytest.raises(ConfigError, match='dead_band'):
        TimeDomainPassivity(rate=RATE, dead_band=float('nan'), max_rate=1.0)
    controller = TimeDomainPassivity(rate=RATE, dead_band=0.0, max_rate=100.0, gain=25.0)
    assert controller.gain_in_force == 0.0
    with pytest.raises(ConfigError, match='b must be finite'):
        controller.set_gain(-1.0)
    assert po_pc_rate(1.0, 0.0, 1e-3, dead_band=0.0, max_rate=100.0) == (100.0, 1.0)  # v = 0: all carried


#: SHA-256 of every loop field of two reference runs, computed with the code before ``passivity.method``
#: existed (commit 8a72e35): the paper's law must give these numbers bit for bit.
PAPER_FINGERPRINTS = {
    'servo_friction_noise': '66fc58a08df735904a5cbc5e753bdea8f0a306e2688d94075737bfff83546761',
    'delay_step_b100': '5e8df98762a361ab3e1f3ca5cf2a08c9efce3b700b29de91e9b7f82311970229',
}
OLD_FIELDS = {'displacement_demand': ('x', 'v'), 'actuator_command': ('x', 'force_feedforward'),
              'physical_feedback': ('x', 'f'),
              'numerical_state': ('x', 'v', 'excitation', 'interface_force', 'damper_force', 'damper_rate'),
              'passivity_damping': ('damper_rate',),
              'energy': ('e_physical', 'e_numerical', 'delta_e', 'damper_rate', 'damper_force', 'gain')}


@pytest.mark.parametrize('method', [None, 'paper'])
def test_method_paper_is_unchanged_bit_for_bit(method: str | None) -> None:
    configs = {
        'servo_friction_noise': {
            'numerical': {'excitation.type': 'sweep', 'excitation.amplitude': 15.0, 'excitation.f_start': 5.0,
                          'excitation.f_end': 15.0, 'excitation.sweep_duration': 1.5, 'duration': 1.5},
            'rig_sim': {'actuator.model': 'servo', 'friction.coulomb': 3.0, 'encoder.resolution': 1e-6,
                        'load_cell.noise': 0.05, 'seed': 11},
            'passivity': {'b': 25.0, 'velocity_cutoff': 200.0}},
        'delay_step_b100': {**DELAY_STEP, 'passivity': {'b': 100.0}},
    }
    for name, config in configs.items():
        if method is not None:
            config['passivity']['method'] = method
        run = run_reference(config)
        digest = hashlib.sha256()
        for topic, columns in OLD_FIELDS.items():
            for column in columns:
                digest.update(np.ascontiguousarray(run.traces[topic][column], dtype='<f8').tobytes())
        assert digest.hexdigest() == PAPER_FINGERPRINTS[name], name
        assert np.all(run.traces['energy']['carried_energy'] == 0.0)


OLD_ENERGY = '''std_msgs/Header header
uint64 step
float64 e_physical
float64 e_numerical
float64 delta_e
float64 damper_rate
float64 damper_force
float64 gain
'''


@pytest.mark.parametrize('frame_id', ['', 'site_a'])
def test_an_energy_sample_recorded_before_carried_energy_reads_with_it_zero(frame_id: str) -> None:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from rtht_analysis.bag import deserialize
    from rtht_common.bagfile import typestore

    old = get_typestore(Stores.ROS2_JAZZY)
    old.register(get_types_from_msg(OLD_ENERGY, 'rtht_msgs/msg/Energy'))
    energy, header, stamp = (old.types[name] for name in ('rtht_msgs/msg/Energy', 'std_msgs/msg/Header',
                                                           'builtin_interfaces/msg/Time'))
    sample = energy(header=header(stamp=stamp(sec=1, nanosec=2), frame_id=frame_id), step=3, e_physical=1.0,
                    e_numerical=2.0, delta_e=-1.0, damper_rate=4.0, damper_force=5.0, gain=6.0)
    read = deserialize(typestore(), old.serialize_cdr(sample, 'rtht_msgs/msg/Energy'), 'rtht_msgs/msg/Energy')
    assert (read.step, read.delta_e, read.gain, read.carried_energy) == (3, -1.0, 6.0, 0.0)
    assert read.header.frame_id == frame_id
