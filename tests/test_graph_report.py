"""Integration: rtht analyze on a recorded bag, rtht margins, and the short version of rtht report."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rtht_bringup.launcher import run_test

pytestmark = pytest.mark.graph


def test_analyze_a_recorded_sine(tmp_path: Path) -> None:
    config = {'numerical': {'excitation.type': 'sine', 'excitation.frequency': 5.0, 'excitation.amplitude': 10.0,
                            'duration': 2.0},
              'rig_sim': {'actuator.model': 'delay', 'specimen.model': 'linear'}, 'passivity': {'b': 0.0}}
    result = run_test(config, tmp_path / 'run', progress=None)
    completed = subprocess.run(['rtht', 'analyze', str(result.bag), '--json', '--plots', str(tmp_path / 'plots')],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    summary = json.loads(completed.stdout)
    assert summary['stable'] and summary['outcome'] == 'finished'
    # x_P is x_N delayed by 3 ms: J1 and the sine fit see it.
    assert summary['tracking']['J1_delay_s'] == pytest.approx(0.003, abs=2e-4)
    assert summary['sine']['phase_lag_vs_numerical_deg'] == pytest.approx(360 * 5.0 * 0.003, abs=0.5)
    assert summary['energy']['final_delta_e_J'] > 0
    for figure in ('displacement.png', 'energy.png'):
        assert (tmp_path / 'plots' / figure).stat().st_size > 0
    text = subprocess.run(['rtht', 'analyze', str(result.bag)], capture_output=True, text=True, timeout=120).stdout
    assert 'J1 delay 3.0' in text and 'limit cycle' in text
    # Without the run's params.yaml the analysis would silently use the defaults: refused.
    (tmp_path / 'run' / 'params.yaml').rename(tmp_path / 'kept.yaml')
    refused = subprocess.run(['rtht', 'analyze', str(result.bag)], capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and 'pass them with --params FILE' in refused.stderr
    assert refused.stderr.count('\n') == 1
    again = subprocess.run(['rtht', 'analyze', str(result.bag), '--params', str(tmp_path / 'kept.yaml')],
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and 'J1 delay 3.0' in again.stdout


@pytest.mark.parametrize('command', ['analyze', 'identify'])
def test_a_missing_or_corrupt_bag_is_one_clear_line(tmp_path: Path, command: str) -> None:
    missing = subprocess.run(['rtht', command, str(tmp_path / 'nothing')], capture_output=True, text=True,
                             timeout=120)
    assert missing.returncode == 2 and missing.stderr == f'rtht {command}: bag {tmp_path}/nothing does not exist\n'
    corrupt = tmp_path / 'corrupt'
    corrupt.mkdir()
    (corrupt / 'metadata.yaml').write_text('rosbag2_bagfile_information: [not, a, bag]\n')
    answer = subprocess.run(['rtht', command, str(corrupt)], capture_output=True, text=True, timeout=120)
    assert answer.returncode == 2 and answer.stderr == (
        f'rtht {command}: bag {corrupt} cannot be read: {corrupt}/metadata.yaml is not rosbag2 metadata (it needs a '
        "mapping rosbag2_bagfile_information: with the bag's version, storage and files)\n")
    (corrupt / 'metadata.yaml').write_text('rosbag2_bagfile_information: {\n')  # not YAML: file, line and column
    answer = subprocess.run(['rtht', command, str(corrupt)], capture_output=True, text=True, timeout=120)
    assert answer.returncode == 2 and answer.stderr.startswith(
        f'rtht {command}: bag {corrupt} cannot be read: {corrupt}/metadata.yaml, line 2, column 1: ')
    assert answer.stderr.count('\n') == 1 and 'Traceback' not in answer.stderr


def _continuous_tf2_boundary() -> float:
    """Stiffness where (s^2 + 10 s + 1000)(s^2 + 223.8 s + 61660) + k_P 72590 gets a right-half-plane root."""
    low, high = 1000.0, 5000.0
    for _ in range(50):
        middle = 0.5 * (low + high)
        poly = np.polymul([1.0, 10.0, 1000.0], [1.0, 223.8, 61660.0])
        poly[-1] += middle * 72590.0
        low, high = (low, middle) if np.max(np.roots(poly).real) > 0 else (middle, high)
    return low


def test_margins_command_gives_the_boundary_of_the_papers_g_of_s(tmp_path: Path) -> None:
    """``rtht margins --json`` for the paper's G(s) in lockstep: the continuous root locus (2.19 N/mm)."""
    completed = subprocess.run(['rtht', 'margins', '--set', 'rig_sim.actuator.model=tf2', '--json',
                                '--plot', str(tmp_path / 'margins.png')],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    figures = json.loads(completed.stdout)
    assert figures['actuator_model'] == 'tf2' and figures['timing'] == 'lockstep'
    assert figures['critical_stiffness_N_per_m'] == pytest.approx(_continuous_tf2_boundary(), rel=0.01)
    # Cubic specimen: the tangent stiffness 3 k3 x^2 + k1 reaches the boundary at that amplitude.
    x = figures['critical_displacement_m']
    assert 3 * 1.4e6 * x * x + 2130.0 == pytest.approx(figures['critical_stiffness_N_per_m'], rel=1e-6)
    assert (tmp_path / 'margins.png').stat().st_size > 0
    text = subprocess.run(['rtht', 'margins', '--set', 'rig_sim.actuator.model=tf2'], capture_output=True,
                          text=True, timeout=120).stdout
    assert f'unstable above k_P = {figures["critical_stiffness_N_per_m"] / 1e3:.3f} N/mm' in text


def test_margins_refuses_a_configuration_it_does_not_model() -> None:
    completed = subprocess.run(['rtht', 'margins', '--set', 'transfer.compensator=polynomial'],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2 and 'compensator=none' in completed.stderr


def test_margins_describing_function_command(tmp_path: Path) -> None:
    """``rtht margins --describing-function``: the prediction along the Fig. 16a drive, as JSON and a figure;
    the physics is checked against runs of the loop in ``rtht_analysis/test/test_describing.py``."""
    completed = subprocess.run(['rtht', 'margins', '--describing-function', '--params',
                                'src/rtht_bringup/config/rig_calibrated.yaml', '--amplitudes', '0.05', '2', '3',
                                '--no-sweep-boundary', '--json', '--plot', str(tmp_path / 'df.png')],
                               capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr
    result = json.loads(completed.stdout)
    cycle = result['limit_cycle']
    assert cycle['drive_frequency_hz'] == 0.1 and cycle['drive_amplitude_m'] == 0.005
    assert len(cycle['mean_growth_per_s']) == 3
    assert cycle['verdict'] in ('limit cycle', 'decays', 'diverges', 'diverges above')
    assert result['sweep_boundary'] is None
    assert (tmp_path / 'df.png').stat().st_size > 0
    refused = subprocess.run(['rtht', 'margins', '--describing-function', '--set', 'numerical.mode=displacement'],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and 'displacement' in refused.stderr


# 39 short runs of the composed graph (two at a time) and the analyses: about 4 minutes on this 2-core host
# (measured), so over the default 300 s; the limit leaves room for a host several times slower. A timeout
# kills rtht; its nodes then end with it.
@pytest.mark.timeout(2000)
def test_quick_report_runs_every_experiment(tmp_path: Path) -> None:
    completed = subprocess.run(['rtht', 'report', '--quick', '--out', str(tmp_path / 'report')],
                               capture_output=True, text=True, timeout=1900)
    assert completed.returncode == 0, completed.stderr[-3000:]
    report = (tmp_path / 'report' / 'REPORT.md').read_text()
    assert "## Our figures beside the paper's" in report and '--quick' in report
    for figure in ('fig7_actuator', 'fig8_frf', 'fig10_margins', 'fig11_frf', 'fig12_energy', 'fig13_step',
                   'fig14_impulse', 'fig16_0.1Hz', 'fig17_20Hz', 'describing'):
        assert (tmp_path / 'report' / 'figures' / f'{figure}.png').stat().st_size > 0
        assert f'figures/{figure}.png' in report
    assert '| Fig. 8 | 20 kN/m, 3 ms delay, b = 0 | unstable | aborted | agrees |' in report
    assert '## Calibration (Fig. 7, 10, 11, 15 and 16a)' in report and '| calibrated rig |' in report
    assert '| Fig. 13 | step to 10 mm without passivity control (b = 0) |' in report
    assert '| Fig. 16b | phase lag at 30 Hz vs emulated: uncompensated / friction / friction+lag / passivity |' \
        in report
    assert '| Fig. 16a | limit-cycle reduction at 0.1 Hz, friction+lag |' in report
    assert '| Fig. 16a | describing function along the 0.1 Hz drive, uncompensated |' in report
    assert '## Passivity control without trial and error: tuned b and PO/PC' in report
    assert (tmp_path / 'report' / 'figures' / 'passivity_comparison.png').stat().st_size > 0
    for experiment in ('Fig. 11 sweep', 'Fig. 13 step', 'Fig. 14 impulse', 'Fig. 16a limit cycle'):
        assert f'### {experiment}' in report, experiment
    assert '| PO/PC |' in report and '| tuned b = ' in report
