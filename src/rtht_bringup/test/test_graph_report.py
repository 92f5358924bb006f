"""Integration: rtht analyze on a recorded bag, rtht margins, and the short version of rtht report."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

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
    assert (tmp_path / 'plots' / 'displacement.png').stat().st_size > 0
    text = subprocess.run(['rtht', 'analyze', str(result.bag)], capture_output=True, text=True, timeout=120).stdout
    assert 'J1 delay 3.0' in text and 'limit cycle' in text


def test_margins_command_prints_the_boundary(tmp_path: Path) -> None:
    completed = subprocess.run(['rtht', 'margins', '--plot', str(tmp_path / 'margins.png')],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    assert 'delay margin negative above k_P = 2.68' in completed.stdout
    assert (tmp_path / 'margins.png').stat().st_size > 0


def test_quick_report_runs_every_experiment(tmp_path: Path) -> None:
    completed = subprocess.run(['rtht', 'report', '--quick', '--out', str(tmp_path / 'report')],
                               capture_output=True, text=True, timeout=900)
    assert completed.returncode == 0, completed.stderr[-3000:]
    report = (tmp_path / 'report' / 'REPORT.md').read_text()
    assert "## Our figures beside the paper's" in report and '--quick' in report
    for figure in ('fig8_frf', 'fig10_margins', 'fig11_frf', 'fig12_energy', 'fig13_step', 'fig14_impulse',
                   'fig16_0.1Hz', 'fig17_20Hz'):
        assert (tmp_path / 'report' / 'figures' / f'{figure}.png').stat().st_size > 0
        assert f'figures/{figure}.png' in report
    assert '| Fig. 8 | 20 kN/m, 3 ms delay, b = 0 | unstable | aborted | agrees |' in report
